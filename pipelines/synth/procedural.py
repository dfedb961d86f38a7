"""Procedural layouts: multi-room homes and offices in the Atlanta world, furnished from the catalog.

The footprint (a rectangle whose sides are, with probability `free_angle_fraction`, turned to free
angles, and whose corners may be cut at free angles) is split recursively into convex rooms (a
binary space partition; each split line free-angled with the same probability). Shared edges become
interior walls, boundary edges exterior walls. A spanning tree of the room adjacency gets doors, so
every room is reachable; exterior walls get windows. Objects are placed room by room (see catalog.py)
and a placement is refused when it would collide or cut the robot's way between the room's doors.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from pipelines.synth.catalog import CLASSES, ROOM_TABLE, ObjectClass, in_label_set
from pipelines.synth.grid import Grid, box_corners, on_robot_floor, robot_floor, wall_pieces_2d
from pipelines.synth.layout import PASSABLE_KINDS, Layout, Opening, Room, SceneObject, Wall

_EPS = 1e-6
_END_MARGIN = 0.3  # openings keep this far from wall ends (m)
_GRID_RES = 0.02
_MIN_EDGE = 0.4  # shortest wall a split may create (m)
# A room's way between its doors must be this much wider than the robot: the drive planner rasterizes
# at 5 cm (trajectory._RES), which narrows a passage by up to a cell.
_WAY_MARGIN_M = 0.05


def generate_layout(config: dict, seed: int) -> Layout:
    """A furnished layout from the configuration's layout keys (docs/synth.md) and a seed."""
    rng = np.random.default_rng(seed)
    n_rooms = int(rng.integers(config["rooms_min"], config["rooms_max"] + 1))
    cells, corridor = _partition(n_rooms, config, rng)
    height = float(rng.uniform(*config["ceiling_height"]))
    categories = _categories(cells, corridor, config["building"], rng)
    rooms = tuple(
        Room(i + 1, categories[i], tuple(map(tuple, np.round(c, 4).tolist())), height)
        for i, c in enumerate(cells)
    )
    walls = _walls(cells, height, config, rng, start=0 if corridor else int(np.argmax(_areas(cells))))
    layout = Layout(f"{config['building']}-{seed}", rooms, walls)
    return layout.with_objects(Furnisher(layout, config, rng).furnish())


# ---- partition -------------------------------------------------------------------------------------


def _areas(cells: list[np.ndarray]) -> np.ndarray:
    return np.array([abs(_signed_area(c)) for c in cells])


def _signed_area(poly: np.ndarray) -> float:
    """Shoelace area of a polygon (N, 2), positive when counter-clockwise."""
    q = np.roll(poly, -1, axis=0)
    return 0.5 * float((poly[:, 0] * q[:, 1] - poly[:, 1] * q[:, 0]).sum())


def _rot(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _split(poly: np.ndarray, point: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut a convex polygon by the line through point along direction: (left part, right part)."""
    n = np.array([-direction[1], direction[0]])
    s = (poly - point) @ n
    left, right = [], []
    for i in range(len(poly)):
        a, b, sa, sb = poly[i], poly[(i + 1) % len(poly)], s[i], s[(i + 1) % len(poly)]
        if sa >= -_EPS:
            left.append(a)
        if sa <= _EPS:
            right.append(a)
        if (sa > _EPS and sb < -_EPS) or (sa < -_EPS and sb > _EPS):
            x = a + (b - a) * sa / (sa - sb)
            left.append(x)
            right.append(x)
    return np.array(left), np.array(right)


def _min_width(poly: np.ndarray) -> float:
    """Smallest width of a convex polygon (over its edge normals)."""
    if len(poly) < 3:
        return 0.0
    e = np.roll(poly, -1, axis=0) - poly
    n = np.stack([-e[:, 1], e[:, 0]], 1) / np.linalg.norm(e, axis=1, keepdims=True)
    proj = poly @ n.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def _footprint(n_rooms: int, config: dict, rng: np.random.Generator) -> np.ndarray:
    """A convex footprint: a rectangle with some sides turned and some corners cut at free angles."""
    area = n_rooms * config["room_area_m2"] * rng.uniform(0.85, 1.15)
    aspect = rng.uniform(2.0, 2.6) if config["corridor"] else rng.uniform(1.0, 1.6)
    w, d = math.sqrt(area * aspect), math.sqrt(area / aspect)
    p = config["free_angle_fraction"]
    # sides as lines (point, direction), counter-clockwise; turning one about its midpoint keeps convexity
    lines = [((w / 2, 0), (1, 0)), ((w, d / 2), (0, 1)), ((w / 2, d), (-1, 0)), ((0, d / 2), (0, -1))]
    lines = [
        (np.array(pt, float), _rot(np.array(u, float), rng.choice([-1, 1]) * rng.uniform(0.14, 0.35)))
        if rng.random() < p and not config["corridor"]
        else (np.array(pt, float), np.array(u, float))
        for pt, u in lines
    ]
    poly = np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)])
    for k in range(4):
        if rng.random() < p / 2:
            corner = poly[k] if k < len(poly) else poly[0]
            centroid = poly.mean(axis=0)
            direction = _rot((centroid - corner) / np.linalg.norm(centroid - corner), math.pi / 2)
            cut = corner + (centroid - corner) * rng.uniform(0.12, 0.22)
            poly = _split(poly, cut, direction)[1]
    return poly


def _intersect(l1: tuple[np.ndarray, np.ndarray], l2: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    (p1, u1), (p2, u2) = l1, l2
    t = np.linalg.solve(np.stack([u1, -u2], 1), p2 - p1)[0]
    return p1 + t * u1


def _partition(n_rooms: int, config: dict, rng: np.random.Generator) -> tuple[list[np.ndarray], bool]:
    """Convex room cells; with a corridor, cell 0 is a corridor strip every other room touches."""
    poly = _footprint(n_rooms, config, rng)
    p, min_w = config["free_angle_fraction"], config["room_min_width"]
    corridor = bool(config["corridor"]) and n_rooms >= 3
    if corridor:
        cw = rng.uniform(1.6, 2.0)
        mid = poly.mean(axis=0)
        half = np.array([0.0, cw / 2])
        south, rest = _split(poly, mid - half, np.array([-1.0, 0.0]))
        hall, north = _split(rest, mid + half, np.array([-1.0, 0.0]))
        cells, fixed = [hall, south, north], 1
    else:
        cells, fixed = [poly], 0
    for _ in range(400):
        if len(cells) >= n_rooms:
            break
        areas = _areas(cells)
        areas[:fixed] = 0
        k = int(rng.choice(len(cells), p=areas**2 / (areas**2).sum()))
        cell = cells[k]
        ext = np.ptp(cell, axis=0)
        if corridor:
            axis = np.array([0.0, 1.0])
        else:
            axis = np.array([0.0, 1.0]) if ext[0] >= ext[1] else np.array([1.0, 0.0])
        if rng.random() < p:
            axis = _rot(axis, rng.choice([-1, 1]) * rng.uniform(0.17, 0.6))
        normal = np.array([axis[1], -axis[0]])
        point = cell.mean(axis=0) + normal * rng.uniform(-0.2, 0.2) * float(np.ptp(cell @ normal))
        a, b = _split(cell, point, axis)
        if (
            len(a) >= 3
            and len(b) >= 3
            and min(_min_width(a), _min_width(b)) >= min_w
            and not _short_edges(np.concatenate(cells), np.concatenate([a, b]))
        ):
            cells[k : k + 1] = [a, b]
    return cells, corridor


def _short_edges(old: np.ndarray, new: np.ndarray) -> bool:
    """Whether a split's new vertices come within _MIN_EDGE of an existing one (of any cell): that
    would make a wall stub shorter than the walls' thickness, hidden inside the joint."""
    d = np.linalg.norm(new[:, None] - old[None], axis=2)
    fresh = d.min(1) > _EPS
    return bool(((d[fresh] > _EPS) & (d[fresh] < _MIN_EDGE)).any())


def _categories(
    cells: list[np.ndarray], corridor: bool, building: str, rng: np.random.Generator
) -> list[str]:
    """Room categories by size: the largest room is the living room, the smallest the bathroom."""
    order = np.argsort(-_areas(cells))
    if building == "office":
        ranked = ["office"] * len(cells)
        ranked[-1] = "bathroom"
        if len(cells) >= 4:
            ranked[-2] = "kitchen"
    else:
        extra = [str(c) for c in rng.permutation(["bedroom", "dining room", "office", "bedroom"])]
        ranked = [*["living room", "kitchen", "bedroom", *extra][: len(cells) - 1], "bathroom"]
        ranked = ranked if len(cells) > 1 else ["living room"]
    out = [""] * len(cells)
    for rank, cell in enumerate(order):
        out[cell] = ranked[rank]
    if corridor:
        out[0] = "corridor"
    return out


# ---- walls -----------------------------------------------------------------------------------------


def boundary_edges(cells: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray, int, int | None]]:
    """Maximal boundary segments (a, b, cell, neighbour cell or None) with T-junctions resolved; each once."""
    verts = np.concatenate(cells)
    out, seen = [], set()
    for ci, poly in enumerate(cells):
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            length = float(np.linalg.norm(b - a))
            u = (b - a) / length
            rel = verts - a
            t = rel @ u
            on = (np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0]) < 1e-5) & (t > 1e-4) & (t < length - 1e-4)
            ts = np.unique(np.concatenate([[0.0, length], t[on]]))
            runs: list[list] = []
            for t0, t1 in itertools.pairwise(ts):
                mid = a + u * (t0 + t1) / 2
                nb = next(
                    (cj for cj, q in enumerate(cells) if cj != ci and _point_on_boundary(q, mid, 1e-5)), None
                )
                if runs and runs[-1][2] == nb:
                    runs[-1][1] = t1
                else:
                    runs.append([t0, t1, nb])
            for t0, t1, nb in runs:
                p0, p1 = a + u * t0, a + u * t1
                key = (frozenset((ci, nb)), tuple(sorted((tuple(np.round(p0, 4)), tuple(np.round(p1, 4))))))
                if key not in seen:
                    seen.add(key)
                    out.append((p0, p1, ci, nb))
    return out


def edge_wall(
    k: int,
    a: np.ndarray,
    b: np.ndarray,
    cell: int,
    neighbour: int | None,
    thickness: float,
    height: float,
    openings: list[Opening],
) -> Wall:
    """The wall of boundary edge k (a → b, between cells `cell` and `neighbour`, None outside); wall ids
    are k + 1 and room ids cell index + 1."""
    return Wall(
        k + 1,
        tuple(np.round(a, 4).tolist()),
        tuple(np.round(b, 4).tolist()),
        round(float(thickness), 4),
        height,
        tuple(openings),
        (cell + 1,) if neighbour is None else (cell + 1, neighbour + 1),
    )


def _walls(
    cells: list[np.ndarray], height: float, config: dict, rng: np.random.Generator, start: int
) -> tuple:
    edges = boundary_edges(cells)
    thickness = [
        rng.uniform(*(config["exterior_thickness"] if nb is None else config["interior_thickness"]))
        for _, _, _, nb in edges
    ]
    door_w = config["door_width"]
    door_h = min(2.05, height - 0.2)
    doors: dict[int, float] = {}  # edge → door width
    # BFS spanning tree over the room adjacency (through walls long enough for a door), random order
    adjacency: dict[int, list[int]] = {}
    for k, (a, b, ci, nb) in enumerate(edges):
        if nb is not None and np.linalg.norm(b - a) >= door_w[1] + 2 * _END_MARGIN:
            adjacency.setdefault(ci, []).append(k)
            adjacency.setdefault(nb, []).append(k)
    visited, queue = {start}, [start]
    while queue:
        room = queue.pop(0)
        for k in rng.permutation(adjacency.get(room, [])):
            other = edges[k][3] if edges[k][2] == room else edges[k][2]
            if other not in visited:
                visited.add(other)
                queue.append(other)
                doors[int(k)] = rng.uniform(*door_w)
            elif int(k) not in doors and rng.random() < config["extra_door_probability"] / 2:
                doors[int(k)] = rng.uniform(*door_w)
    walls, next_opening = [], 1
    for k, (a, b, ci, nb) in enumerate(edges):
        length = float(np.linalg.norm(b - a))
        openings = []
        if k in doors:
            openings.append(("door", doors[k], (0.0, door_h)))
        elif nb is None and length >= 1.4 + 2 * _END_MARGIN and rng.random() < config["window_probability"]:
            width = rng.uniform(0.8, min(1.8, length - 2 * _END_MARGIN))
            top = min(2.2, height - 0.15)
            openings.append(("window", width, (rng.uniform(0.75, 1.0), top)))
        ops = []
        for kind, width, z in openings:
            c = rng.uniform(_END_MARGIN + width / 2, length - _END_MARGIN - width / 2)
            ops.append(Opening(next_opening, kind, (round(c - width / 2, 4), round(c + width / 2, 4)), z))
            next_opening += 1
        walls.append(edge_wall(k, a, b, ci, nb, thickness[k], height, ops))
    return tuple(walls)


# ---- objects ---------------------------------------------------------------------------------------


@dataclass
class _Placed:
    obj: SceneObject
    corners: np.ndarray  # (4, 2)
    z: tuple[float, float]
    support: int | None = None  # instance id of the object it stands on


def _box_faces(centre: np.ndarray, size: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (5, 3) on a box: its top centre and its side centres at 60 % height; their normals."""
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    normals = np.array([[0.0, 0.0, 1.0], x, -x, y, -y])
    reach = np.array([size[2], size[0], size[0], size[1], size[1]]) / 2
    points = centre + normals * reach[:, None]
    points[1:, 2] += 0.1 * size[2]
    return points, normals


def _segments_blocked(
    start: np.ndarray, end: np.ndarray, centres: np.ndarray, sizes: np.ndarray, yaws: np.ndarray
) -> np.ndarray:
    """(S, B) bool: segment start→end (S, 3) crosses box b (slab test in its frame, 1 mm inside)."""
    c, s = np.cos(yaws), np.sin(yaws)  # synth's own on purpose: pipelines/synth/__init__.py
    rel = start[:, None, :] - centres[None]
    d = np.broadcast_to((end - start)[:, None, :], rel.shape)

    def local(v: np.ndarray) -> np.ndarray:
        return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)

    p, q = local(rel), local(d)
    q = np.where(np.abs(q) < 1e-12, 1e-12, q)
    half = sizes[None] / 2 - 1e-3
    t1, t2 = (-half - p) / q, (half - p) / q
    t_in = np.minimum(t1, t2).max(-1)
    t_out = np.maximum(t1, t2).min(-1)
    return (t_in < t_out) & (t_out > 0) & (t_in < 1)


def _segments_leave(start: np.ndarray, end: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(S,) bool: segment start→end ((S, 2) each) properly crosses an edge of polygon (E, 2): a sight
    line between two points of a non-convex room that passes behind one of its reflex corners."""

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    d = (end - start)[:, None]
    e = (np.roll(poly, -1, axis=0) - poly)[None]
    w = poly[None] - start[:, None]
    denom = cross(d, e)
    ok = np.abs(denom) > 1e-12
    denom = np.where(ok, denom, 1.0)
    t, s = cross(w, e) / denom, cross(w, d) / denom
    return (ok & (t > 1e-6) & (t < 1 - 1e-6) & (s > 1e-6) & (s < 1 - 1e-6)).any(1)


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (N, 2); touching is not overlapping."""
    for poly in (a, b):
        e = np.roll(poly, -1, axis=0) - poly
        axes = np.stack([-e[:, 1], e[:, 0]], 1)
        pa, pb = a @ axes.T, b @ axes.T
        if ((pa.max(0) < pb.min(0) + 1e-9) | (pb.max(0) < pa.min(0) + 1e-9)).any():
            return False
    return True


class Furnisher:
    """Places the catalog's objects room by room, keeping every room walkable between its doors."""

    def __init__(self, layout: Layout, config: dict, rng: np.random.Generator):
        self.layout, self.config, self.rng = layout, config, rng
        self.grid = Grid.around(layout, _GRID_RES)
        self.walkable = self.grid.free_space(layout)
        blocked = ~self.walkable
        for wall in layout.walls:  # no object in a door's swing, nothing hung over a window
            for piece in wall_pieces_2d(wall, kinds=()):
                self.grid.fill(blocked.view(np.uint8), piece, 1)
        self.floor_blocked = blocked.copy()
        self.mount_blocked = blocked.copy()
        for wall, op in layout.openings:
            a, u = np.asarray(wall.start), (np.asarray(wall.end) - wall.start) / wall.length
            centre = a + u * (op.along[0] + op.along[1]) / 2
            if op.kind in PASSABLE_KINDS:
                zone = box_corners(centre, np.array([op.along[1] - op.along[0] + 0.2, 1.8]), wall.azimuth)
                self.grid.fill(self.floor_blocked.view(np.uint8), zone, 1)
            zone = box_corners(centre, np.array([op.along[1] - op.along[0] + 0.1, 0.6]), wall.azimuth)
            self.grid.fill(self.mount_blocked.view(np.uint8), zone, 1)
        self.radius = config["robot_radius"]
        self.drivable = {r.id for r in layout.rooms if on_robot_floor(layout, r)}  # rooms the robot can enter
        self.placed: list[_Placed] = []
        self._discs: list[tuple[float, ...]] = []  # per placed object: x, y, radius, z0, z1
        self._eyes_cache: tuple = (None,)
        self._room_masks: dict[int, np.ndarray] = {}

    def furnish(self) -> tuple[SceneObject, ...]:
        """Every room's objects, without those hidden from everywhere the robot can go (renumbered)."""
        for room in self.layout.rooms:
            for label, distractor in self._wishlist(room.category):
                self._place(room, label, distractor)
        # a later object can hide an earlier one or wall off the only spots it was seen from
        hidden = self._hidden(self.placed, range(len(self.placed)))
        dropped = {p.obj.instance for p, h in zip(self.placed, hidden, strict=True) if h}
        kept = [p for p in self.placed if p.obj.instance not in dropped and p.support not in dropped]
        return tuple(replace(p.obj, instance=i + 1) for i, p in enumerate(kept))

    def _eyes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(E, 3) camera positions every 30 cm where the robot can go (connected to the doors) and their
        grid rows and columns; cached until the walkable floor changes."""
        if self._eyes_cache[0] is self.walkable:
            return self._eyes_cache[1:]
        ok = self.grid.clearance(self.walkable) > self.radius
        _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
        doors = [
            np.round(self.grid.to_px(_opening_centre(w, o))).astype(int) for w, o in self.layout.openings
        ]
        ids = {int(labels[r, c]) for c, r in doors if 0 <= r < ok.shape[0] and 0 <= c < ok.shape[1]} - {0}
        reach = np.isin(labels, list(ids)) if ids else ok
        step = round(0.3 / _GRID_RES)
        rr, cc = np.nonzero((reach & ok)[::step, ::step])
        xy = self.grid.to_world(rr * step, cc * step)
        eye_z = robot_floor(self.layout) + self.config["camera_height"]
        eyes = np.column_stack([xy, np.full(len(xy), eye_z)])
        self._eyes_cache = (self.walkable, eyes, rr * step, cc * step)
        return self._eyes_cache[1:]

    def _hidden(self, placed: list[_Placed], which: range | list[int]) -> np.ndarray:
        """Per object in `which`: no face point is in sight of any eye in its room past the other objects'
        boxes and the room's own reflex corners (rooms need not be convex)."""
        eyes, rows, cols = self._eyes()
        rooms = {r.id: r for r in self.layout.rooms}
        centres = np.array([p.obj.centre for p in placed])
        sizes = np.array([p.obj.size for p in placed])
        yaws = np.array([p.obj.yaw for p in placed])
        hidden = np.ones(len(which), bool)
        for j, k in enumerate(which):
            points, normals = _box_faces(centres[k], sizes[k], yaws[k])
            room = rooms[placed[k].obj.room]
            inside = self._room_mask(room)[rows, cols]
            near = eyes[
                inside & (np.linalg.norm(eyes[:, :2] - centres[k, :2], axis=1) < self.config["depth_max_m"])
            ]
            e, f = np.nonzero(((near[:, None, :] - points[None]) * normals[None]).sum(-1) > 0)
            if len(e):
                blocked = _segments_blocked(near[e], points[f], centres, sizes, yaws)
                blocked[:, k] = False
                around = _segments_leave(near[e, :2], points[f, :2], np.asarray(room.polygon))
                hidden[j] = bool((blocked.any(1) | around).all())
        return hidden

    def _wishlist(self, category: str) -> list[tuple[str, bool]]:
        """Classes for one room: the table's rows (OOD rows kept with `ood_rate`) plus distractors."""
        items = []
        for label, lo, hi in ROOM_TABLE[category]:
            n = int(self.rng.integers(lo, hi + 1))
            if not in_label_set(label):
                n = int(self.rng.binomial(n, min(1.0, self.config["ood_rate"])))
            items += [(label, False)] * n
        own = {row[0] for row in ROOM_TABLE[category]}
        foreign = sorted({r[0] for c, rows in ROOM_TABLE.items() if c != category for r in rows} - own)
        n_extra = int(self.rng.binomial(len(items), self.config["distractor_fraction"]))
        items += [(str(label), True) for label in self.rng.choice(foreign, n_extra)]
        return items

    def _place(self, room: Room, label: str, distractor: bool) -> None:
        cls = CLASSES[label]
        size = np.asarray(cls.size) * self.rng.uniform(1 - cls.jitter, 1 + cls.jitter, 3)
        placement = cls.placement
        for _ in range(40):
            if placement == "beside":
                pose = self._beside(room, size)
                if pose is None:
                    placement = "floor"
                    continue
            elif placement == "on":
                pose = self._on(room, size)
                if pose is None:
                    return
            elif placement in ("wall", "mount"):
                pose = self._against_wall(room, size, cls)
            else:
                pose = self._free(room, size)
            if pose is not None and self._fits(room, pose[0], size, pose[1], placement):
                centre, yaw, *support = pose
                self._discs.append((*centre[:2], float(np.hypot(*size[:2])) / 2, *self._z(centre, size)))
                obj = SceneObject(
                    instance=len(self.placed) + 1,
                    label=label,
                    centre=tuple(np.round(centre, 4).tolist()),
                    size=tuple(np.round(size, 4).tolist()),
                    yaw=round(float(yaw), 5),
                    room=room.id,
                    in_label_set=in_label_set(label),
                    shape=cls.shape,
                    distractor=distractor,
                )
                self.placed.append(
                    _Placed(
                        obj,
                        box_corners(centre, size, yaw),
                        self._z(centre, size),
                        support[0] if support else None,
                    )
                )
                return

    @staticmethod
    def _z(centre: np.ndarray, size: np.ndarray) -> tuple[float, float]:
        return float(centre[2] - size[2] / 2), float(centre[2] + size[2] / 2)

    def _free(self, room: Room, size: np.ndarray) -> tuple[np.ndarray, float]:
        poly = np.asarray(room.polygon)
        lo, hi = poly.min(0), poly.max(0)
        xy = self.rng.uniform(lo, hi)
        edge = np.diff(np.vstack([poly, poly[:1]]), axis=0)
        yaw = float(np.arctan2(*edge[self.rng.integers(len(edge))][::-1]))
        if self.rng.random() < 0.3:
            yaw = float(self.rng.uniform(-math.pi, math.pi))
        return np.array([*xy, room.floor_z + size[2] / 2]), yaw

    def _against_wall(
        self, room: Room, size: np.ndarray, cls: ObjectClass
    ) -> tuple[np.ndarray, float] | None:
        poly = np.asarray(room.polygon)
        if _signed_area(poly) < 0:
            poly = poly[::-1]
        edges = np.roll(poly, -1, axis=0) - poly
        lengths = np.linalg.norm(edges, axis=1)
        k = int(self.rng.choice(len(poly), p=lengths / lengths.sum()))
        if lengths[k] < size[0] + 0.1:
            return None
        u = edges[k] / lengths[k]
        s = self.rng.uniform(size[0] / 2, lengths[k] - size[0] / 2)
        foot = poly[k] + u * s
        wall = next((w for w in self.layout.walls if _point_on_wall(w, foot)), None)
        half_t = wall.thickness / 2 if wall else 0.15
        n = np.array([-u[1], u[0]])  # inward (rooms are counter-clockwise)
        xy = foot + n * (half_t + size[1] / 2 + 0.01)
        return np.array([*xy, room.floor_z + cls.z + size[2] / 2]), float(np.arctan2(u[1], u[0]))

    def _on(self, room: Room, size: np.ndarray) -> tuple[np.ndarray, float, int] | None:
        supports = [p for p in self.placed if p.obj.room == room.id and CLASSES[p.obj.label].support]
        if not supports:
            return None
        sup = supports[int(self.rng.integers(len(supports)))].obj
        free = np.asarray(sup.size[:2]) - np.abs(size[:2]) - 0.02
        if (free <= 0).any():
            return None
        local = self.rng.uniform(-free / 2, free / 2)
        # tall items towards the back (−y, the wall side of wall-placed supports), low ones at the front,
        # so that small objects are not hidden behind bigger ones on the same support
        local[1] = abs(local[1]) * (-1 if size[2] > 0.2 else 1)
        xy = np.asarray(sup.centre[:2]) + _rot(local, sup.yaw)
        top = sup.centre[2] + sup.size[2] / 2
        return np.array([*xy, top + size[2] / 2]), sup.yaw + float(self.rng.uniform(-0.3, 0.3)), sup.instance

    def _beside(self, room: Room, size: np.ndarray) -> tuple[np.ndarray, float] | None:
        tables = [p.obj for p in self.placed if p.obj.room == room.id and p.obj.shape == "table"]
        if not tables:
            return None
        t = tables[int(self.rng.integers(len(tables)))]
        side = int(self.rng.integers(4))
        axis = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])[side]
        half = np.asarray(t.size[:2]) / 2
        along = self.rng.uniform(-0.35, 0.35) * (t.size[1] if side % 2 == 0 else t.size[0])
        local = axis * (half + size[1] / 2 + 0.06) + np.array([-axis[1], axis[0]]) * along
        n = _rot(axis, t.yaw)
        xy = np.asarray(t.centre[:2]) + _rot(local, t.yaw)
        return np.array([*xy, room.floor_z + size[2] / 2]), float(np.arctan2(n[0], -n[1]))

    def _fits(self, room: Room, centre: np.ndarray, size: np.ndarray, yaw: float, placement: str) -> bool:
        """No collision with placed objects or walls, off door zones, and the room stays walkable."""
        corners = box_corners(centre, size, yaw)
        z0, z1 = self._z(centre, size)
        if self.placed:  # separating-axis tests only where bounding circles and heights overlap
            disc = np.array(self._discs)
            near = (
                (np.hypot(*(disc[:, :2] - centre[:2]).T) < disc[:, 2] + np.hypot(*size[:2]) / 2)
                & (disc[:, 3] < z1 - 1e-6)
                & (z0 < disc[:, 4] - 1e-6)
            )
            if any(convex_overlap(corners, self.placed[i].corners) for i in np.flatnonzero(near)):
                return False
        if placement == "on":  # not right behind a taller object on the same support
            candidate = _Placed(
                replace(self.placed[0].obj, centre=tuple(centre), size=tuple(size), yaw=yaw, room=room.id),
                corners,
                (z0, z1),
            )
            return not self._hidden([*self.placed, candidate], [len(self.placed)])[0]
        inner = self.grid.polygon_mask(box_corners(centre, size - 2 * _GRID_RES, yaw))  # may touch walls
        blocked = self.mount_blocked if placement == "mount" else self.floor_blocked
        if (inner & (blocked | ~self._room_mask(room))).any():
            return False
        if placement == "mount":
            return True
        walkable = self.walkable & ~self.grid.polygon_mask(box_corners(centre, size, yaw))
        if not self._walkable_room(room, walkable):
            return False
        self.walkable = walkable
        return True

    def _room_mask(self, room: Room) -> np.ndarray:
        if room.id not in self._room_masks:
            self._room_masks[room.id] = self.grid.polygon_mask(np.asarray(room.polygon))
        return self._room_masks[room.id]

    def _walkable_room(self, room: Room, walkable: np.ndarray) -> bool:
        """The room's doors stay connected for the robot, and most of its floor stays reachable (with
        `_WAY_MARGIN_M` to spare beside the robot, so the drive planner's coarser grid finds the way)."""
        poly = np.asarray(room.polygon)
        (c0, r0), (c1, r1) = (
            np.floor(self.grid.to_px(poly.min(0) - 0.6)),
            np.ceil(self.grid.to_px(poly.max(0) + 0.6)),
        )
        win = np.s_[max(int(r0), 0) : int(r1), max(int(c0), 0) : int(c1)]
        ok = self.grid.clearance(walkable[win]) > self.radius + _WAY_MARGIN_M
        _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
        offset = np.array([win[1].start, win[0].start])
        doors = [  # those the robot can drive through: not down a step, wide enough
            np.round(self.grid.to_px(p)).astype(int) - offset
            for w, o in self.layout.openings
            if o.kind in PASSABLE_KINDS
            and len(w.rooms) != 1
            and set(w.rooms) <= self.drivable
            and o.along[1] - o.along[0] > 2 * (self.radius + _WAY_MARGIN_M)
            and _point_on_boundary(poly, p := _opening_centre(w, o))
        ]
        ids = {int(labels[r, c]) for c, r in doors if 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]}
        if len(ids) != 1 or 0 in ids:
            return not doors
        inside = self._room_mask(room)[win]
        reach = ((labels == ids.pop()) & inside).sum()
        return bool(reach >= 0.4 * (ok & inside).sum() or reach * _GRID_RES**2 > 4.0)


def _opening_centre(wall: Wall, op: Opening) -> np.ndarray:
    a, b = np.asarray(wall.start), np.asarray(wall.end)
    return a + (b - a) * (op.along[0] + op.along[1]) / 2 / wall.length


def _point_on_boundary(poly: np.ndarray, p: np.ndarray, tol: float = 1e-3) -> bool:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
    return bool((np.linalg.norm(a + t[:, None] * ab - p, axis=1) < tol).any())


def _point_on_wall(wall: Wall, p: np.ndarray) -> bool:
    a, b = np.asarray(wall.start), np.asarray(wall.end)
    t = float(np.dot(p - a, b - a) / np.dot(b - a, b - a))
    return 0 <= t <= 1 and float(np.linalg.norm(a + t * (b - a) - p)) < 1e-4
