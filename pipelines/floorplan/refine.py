"""Global refinement (issue item 7): from fused wall faces to a floor plan of walls, openings and rooms.

1. Faces without the evidence of a wall are dropped (fusion.has_wall_evidence; the stage adds back the
   glimpses that span between two walls, `bounded_glimpses`).
2. Each face becomes a centreline candidate: its plane moved back by half its wall's thickness.
3. Parallel candidates closer than `merge_offset_m` (or `merge_sigmas` σ of their centres) that overlap
   (or nearly) are one wall: the two faces of a wall meet at its centre, duplicate faces coincide.
4. Endpoints snap to wall–wall intersections (back by at most `snap_m`, forward by at most `extend_m`).
5. Walls are split where another wall ends on them (T-junctions) or crosses them with `snap_m` to spare
   on all four sides (X-junctions), so every piece separates one pair of spaces, as the wall graph of the
   rooms needs; pieces shorter than `min_wall_length_m` are not reported as walls (those between two
   junctions still close the rooms).
6. Heights run from the floor to the ceiling; openings are attached to the piece they lie on, merged
   across the faces that saw them, told doors from windows (openings.classify) and doors extended to
   the floor.
7. Rooms are the polygons of the wall graph (shapely polygonize) that are rooms (`is_room`): at least
   `min_room_area_m2`, a disc `min_room_width_m` wide fits inside, and at least `min_room_wall_share` of
   the boundary lies on wall pieces rather than on graph-only connectors. The graph, not the reported
   walls, also closes free wall ends that observed walls bound: along the wall's own line to a
   collinear wall (a stretch between two seen pieces, up to `room_bridge_m`), or to another wall's end
   within `snap_m` (two faces' centrelines that stop short of each other).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import polygonize, unary_union

from pipelines.floorplan.fusion import WallFace
from pipelines.floorplan.openings import SIZE_TOL_M, OpeningBox, classify
from pipelines.floorplan.thickness import Thickness, thickness_prior_sigma, weighted_thickness

_MIN_CORNER_SIN = np.sin(np.radians(20.0))  # walls meeting at a smaller angle do not form corners
_NODE_TOL_M = 0.02


@dataclass
class PlanOpening:
    id: int
    wall: int
    kind: str
    start: np.ndarray
    end: np.ndarray
    z0: float
    z1: float
    votes: int


@dataclass
class PlanWall:
    id: int
    start: np.ndarray
    end: np.ndarray
    z0: float
    z1: float
    thickness: Thickness
    face: WallFace
    frames: int
    openings: list[PlanOpening] = field(default_factory=list)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


@dataclass
class PlanRoom:
    id: int
    polygon: np.ndarray  # (K, 2), counter-clockwise, not closed
    area: float


@dataclass
class FloorPlan:
    walls: list[PlanWall]
    rooms: list[PlanRoom]
    floor: float
    ceiling: float

    @property
    def openings(self) -> list[PlanOpening]:
        return [o for w in self.walls for o in w.openings]


@dataclass
class _Line:
    """A 2D centreline u·x ∈ [t0, t1] on the line nv·x = c, nv = (−u_y, u_x), with its member faces."""

    u: np.ndarray
    c: float
    t0: float
    t1: float
    weight: float
    members: list[tuple[WallFace, Thickness]]
    sigma: float = 0.0  # std of c: where the wall's centre is across it

    @property
    def nv(self) -> np.ndarray:
        return np.array([-self.u[1], self.u[0]])

    def point(self, t: float) -> np.ndarray:
        return self.u * t + self.nv * self.c

    def flipped(self) -> _Line:
        return _Line(-self.u, -self.c, -self.t1, -self.t0, self.weight, self.members, self.sigma)


def _face_line(face: WallFace, th: Thickness, config: dict) -> _Line:
    """The centreline of a face: its plane moved back (away from the observer) by half the thickness. Its
    σ across the wall combines the face's offset σ with half the thickness's: a face no opposite face
    paired knows its thickness only to lie in [`thickness_min_m`, `thickness_max_m`] (that uniform
    prior's σ, 12 cm by default), so its centre is uncertain by 6 cm."""
    n2 = face.normal[:2] / np.linalg.norm(face.normal[:2])
    u = np.array([n2[1], -n2[0]])  # nv(u) = n2
    off = face.mean[2] - th.value / 2
    ends = face.anchor + np.outer(face.s_range, face.direction)
    t = np.sort(ends @ u)
    prior = thickness_prior_sigma(config)
    sigma = float(np.hypot(np.sqrt(face.local_cov[2, 2]), (th.std if th.observed else prior) / 2))
    return _Line(u, off, float(t[0]), float(t[1]), float(face.frames * (t[1] - t[0])), [(face, th)], sigma)


def _try_merge(a: _Line, b: _Line, config: dict) -> _Line | None:
    """The merged line of a and b when they are one wall, else None."""
    if abs(a.u[0] * b.u[1] - a.u[1] * b.u[0]) > np.sin(np.radians(config["parallel_tol_deg"])):
        return None
    if a.u @ b.u < 0:
        b = b.flipped()
    tol = max(config["merge_offset_m"], config["merge_sigmas"] * float(np.hypot(a.sigma, b.sigma)))
    if (
        abs(a.nv @ b.point(0.5 * (b.t0 + b.t1)) - a.c) > tol
        or abs(b.nv @ a.point(0.5 * (a.t0 + a.t1)) - b.c) > tol
    ):
        return None
    bt = np.sort([a.u @ b.point(b.t0), a.u @ b.point(b.t1)])
    if max(bt[0] - a.t1, a.t0 - bt[1]) > config["bridge_gap_m"]:
        return None
    w = a.weight + b.weight
    u = a.u * a.weight + b.u * b.weight
    u /= np.linalg.norm(u)
    merged = _Line(u, 0.0, 0.0, 0.0, w, a.members + b.members, min(a.sigma, b.sigma))
    mid = (a.point(0.5 * (a.t0 + a.t1)) * a.weight + b.point(0.5 * (b.t0 + b.t1)) * b.weight) / w
    merged.c = float(merged.nv @ mid)
    ts = [u @ p for p in (a.point(a.t0), a.point(a.t1), b.point(b.t0), b.point(b.t1))]
    merged.t0, merged.t1 = float(min(ts)), float(max(ts))
    return merged


def merge_lines(lines: list[_Line], config: dict) -> list[_Line]:
    """Greedy merging, heaviest first, repeated until no pair merges."""
    lines = sorted(lines, key=lambda ln: -ln.weight)
    changed = True
    while changed:
        changed = False
        out: list[_Line] = []
        for ln in lines:
            for k, other in enumerate(out):
                m = _try_merge(other, ln, config)
                if m is not None:
                    out[k] = m
                    changed = True
                    break
            else:
                out.append(ln)
        lines = out
    return lines


def _intersection(a: _Line, b: _Line) -> np.ndarray | None:
    M = np.array([a.nv, b.nv])
    if abs(np.linalg.det(M)) < _MIN_CORNER_SIN:
        return None
    return np.linalg.solve(M, [a.c, b.c])


def snap_endpoints(lines: list[_Line], config: dict) -> None:
    """Move each free end to the nearest wall–wall intersection within reach (in place)."""
    snap, ext = config["snap_m"], config["extend_m"]
    new = [[ln.t0, ln.t1] for ln in lines]
    for i, a in enumerate(lines):
        for end, t, out_sign in ((0, a.t0, -1.0), (1, a.t1, 1.0)):
            best, best_cost = None, np.inf
            for j, b in enumerate(lines):
                x = None if i == j else _intersection(a, b)
                if x is None:
                    continue
                tau = (a.u @ x - t) * out_sign  # > 0: extension
                tb = b.u @ x
                outside_b = max(b.t0 - tb, tb - b.t1, 0.0)
                if not -snap <= tau <= ext or outside_b > ext:
                    continue
                cost = abs(tau) + outside_b
                if cost < best_cost:
                    best, best_cost = a.u @ x, cost
            if best is not None:
                new[i][end] = float(best)
    for ln, (t0, t1) in zip(lines, new, strict=True):
        ln.t0, ln.t1 = min(t0, t1), max(t0, t1)


def close_gaps(lines: list[_Line], config: dict) -> None:
    """Extend a line (in place) to the ends of other lines that stop on its extension within `extend_m`:
    a wall too short to be seen between a corner and a junction is bridged."""
    ends = [(j, ln.point(t)) for j, ln in enumerate(lines) for t in (ln.t0, ln.t1)]
    for i, ln in enumerate(lines):
        for j, p in ends:
            if j == i or abs(ln.nv @ p - ln.c) > _NODE_TOL_M:
                continue
            t = float(ln.u @ p)
            if ln.t0 - config["extend_m"] <= t < ln.t0:
                ln.t0 = t
            elif ln.t1 < t <= ln.t1 + config["extend_m"]:
                ln.t1 = t


def _crossings(ln: _Line, lines: list[_Line], spare: float) -> list[float]:
    """Positions along `ln` where another line crosses it with at least `spare` of both lines on either
    side (X-junctions, where four rooms meet; an end that only overshoots a wall is no junction)."""
    out = []
    for other in lines:
        x = None if other is ln else _intersection(ln, other)
        if x is None:
            continue
        t, t_other = float(ln.u @ x), float(other.u @ x)
        if ln.t0 + spare <= t <= ln.t1 - spare and other.t0 + spare <= t_other <= other.t1 - spare:
            out.append(t)
    return out


def _end_meets(line: _Line, t: float, others: list[_Line], reach: float) -> _Line | None:
    """The other line whose corner or T-junction with `line` lies within `reach` of its end at t (along
    `line`, and within reach of the other's extent); the nearest such, else None."""
    best, best_d = None, np.inf
    for other in others:
        x = _intersection(line, other)
        if x is None:
            continue
        s, d = float(other.u @ x), abs(float(line.u @ x) - t)
        if d <= reach and other.t0 - reach <= s <= other.t1 + reach and d < best_d:
            best, best_d = other, d
    return best


def _beside(line: _Line, others: list[_Line], dist: float) -> bool:
    """Whether `line` runs beside another (at less than a corner's angle, its middle within `dist` of the
    other's segment): a face of that wall, seen badly, not another wall."""
    mid = line.point(0.5 * (line.t0 + line.t1))
    for o in others:
        if abs(line.u[0] * o.u[1] - line.u[1] * o.u[0]) >= _MIN_CORNER_SIN:
            continue
        s = float(np.clip(o.u @ mid, o.t0, o.t1))
        if np.linalg.norm(o.point(s) - mid) < dist:
            return True
    return False


def bounded_glimpses(
    walls: list[WallFace], glimpses: list[WallFace], config: dict, levels: tuple[float, float] | None = None
) -> list[WallFace]:
    """The glimpsed faces (fusion.is_glimpse) that span between two walls (`walls`: faces with the evidence
    of their own): each end meets a wall at a corner or T-junction within `snap_m`, and those two walls
    do not meet each other near it (a patch straddling their corner is no wall: its middle lies within
    half its length plus `corner_patch_margin_m` of their corner); not one beside a wall (`_beside`,
    within `thickness_max_m`: that wall's face seen badly). A closet's side wall seen in two frames
    through its door runs from the back wall to the front one; furniture faces stand free or touch one
    wall with one end. A glimpse that runs from floor to ceiling (`levels`, within
    `glimpse_full_height_tol_m`: furniture stops short of the ceiling) may also end on another such
    glimpse: a bay's front between its two sides, each seen once. Lines use the default thickness (none
    is paired yet)."""
    default = Thickness(config["default_thickness_m"], float("nan"), False)
    lines = [_face_line(f, default, config) for f in walls]
    glimpse_lines = [_face_line(f, default, config) for f in glimpses]
    full = [_full_height(f, levels, config["glimpse_full_height_tol_m"]) for f in glimpses]
    full_lines = [(j, h) for j, h in enumerate(glimpse_lines) if full[j]]
    reach = config["snap_m"]
    out = []
    for i, (f, g) in enumerate(zip(glimpses, glimpse_lines, strict=True)):
        if _beside(g, lines, config["thickness_max_m"]):
            continue
        bounds = lines + [h for j, h in full_lines if j != i] if full[i] else lines
        a, b = _end_meets(g, g.t0, bounds, reach), _end_meets(g, g.t1, bounds, reach)
        if a is None or b is None or a is b:
            continue
        corner = _intersection(a, b)
        mid = g.point(0.5 * (g.t0 + g.t1))
        if (
            corner is None
            or np.linalg.norm(corner - mid) > 0.5 * (g.t1 - g.t0) + config["corner_patch_margin_m"]
        ):
            out.append(f)
    return out


def _full_height(face: WallFace, levels: tuple[float, float] | None, tol: float) -> bool:
    """Whether the face was seen from within `tol` of the floor to within `tol` of the ceiling (`levels`;
    None: unknown, never)."""
    return levels is not None and face.z_range[0] <= levels[0] + tol and face.z_range[1] >= levels[1] - tol


def split_at_junctions(lines: list[_Line], config: dict) -> list[tuple[_Line, float, float]]:
    """(line, t0, t1) pieces: each line cut where another line's endpoint lies on it (T-junctions) or
    another line crosses it (X-junctions). Stubs shorter than `min_wall_length_m` beyond a line's last
    junction are dropped; a short piece between two junctions is kept (dropping it would disconnect the
    wall graph of the rooms), and build_floorplan leaves it out of the walls."""
    min_len = config["min_wall_length_m"]
    ends = np.array([ln.point(t) for ln in lines for t in (ln.t0, ln.t1)]).reshape(-1, 2)
    owner = np.repeat(np.arange(len(lines)), 2)
    pieces = []
    for i, ln in enumerate(lines):
        on = (np.abs(ends @ ln.nv - ln.c) < _NODE_TOL_M) & (owner != i)
        ts = np.concatenate([ends[on] @ ln.u, _crossings(ln, lines, config["snap_m"])])
        bounds = [ln.t0, *np.unique(ts[(ts > ln.t0 + _NODE_TOL_M) & (ts < ln.t1 - _NODE_TOL_M)]), ln.t1]
        if len(bounds) > 2 and bounds[1] - bounds[0] < min_len:
            bounds.pop(0)
        if len(bounds) > 2 and bounds[-1] - bounds[-2] < min_len:
            bounds.pop()
        pieces += [(ln, float(t0), float(t1)) for t0, t1 in itertools.pairwise(bounds)]
    return pieces


def _face_interval(face: WallFace, ln: _Line) -> np.ndarray:
    ends = face.anchor + np.outer(face.s_range, face.direction)
    return np.sort(ends @ ln.u)


def _overlap(a: np.ndarray, t0: float, t1: float) -> float:
    return max(0.0, min(a[1], t1) - max(a[0], t0))


def _piece_thickness(
    members: list[tuple[WallFace, Thickness]], ln: _Line, t0: float, t1: float, config: dict
) -> Thickness:
    """The pairs of faces measured over the piece, weighted by how much of it they cover; without any,
    the thickness of the observed faces on it; else the default, flagged unobserved."""
    pairs = {id(p): p for _, th in members for p in th.pairs}.values()
    cover = [(p, _overlap(np.sort(p.ends @ ln.u), t0, t1)) for p in pairs]
    cover = [(p, c) for p, c in cover if c > 0]
    if cover:
        value, std = weighted_thickness([p for p, _ in cover], np.array([c for _, c in cover]))
        return Thickness(value, std, True)
    near = {id(p): p for f, th in members if _overlap(_face_interval(f, ln), t0, t1) > 0 for p in th.pairs}
    if not near:
        return Thickness(config["default_thickness_m"], float("nan"), False)
    return Thickness(*weighted_thickness(list(near.values()), np.ones(len(near))), True)


def merge_openings(items: list[tuple[str, float, float, float, float, int]]) -> list:
    """Union of same-kind openings whose intervals along the wall overlap; then a window that overlaps a door
    over more than half its width is that door, seen from the side where furniture against the wall hid its
    lower part (furniture within `opening_margin_m` of the plane votes wall surface)."""
    out: list[list] = []
    for kind, a0, a1, z0, z1, votes in sorted(items, key=lambda x: (x[0], x[1])):
        if out and out[-1][0] == kind and a0 <= out[-1][2]:
            o = out[-1]
            o[2], o[3], o[4], o[5] = max(o[2], a1), min(o[3], z0), max(o[4], z1), o[5] + votes
        else:
            out.append([kind, a0, a1, z0, z1, votes])
    doors = [o for o in out if o[0] == "door"]
    return [
        o
        for o in out
        if o[0] == "door" or all(min(o[2], d[2]) - max(o[1], d[1]) <= (o[2] - o[1]) / 2 for d in doors)
    ]


def build_floorplan(
    faces: list[WallFace],
    thickness: dict[int, Thickness],
    openings: dict[int, list[OpeningBox]],
    floor: float,
    floor_sigma: float,
    ceiling: float,
    config: dict,
) -> FloorPlan:
    """Steps 2–7 of the module docstring over the kept faces; `floor_sigma` is the floor height's std."""
    lines = merge_lines([_face_line(f, thickness[f.id], config) for f in faces], config)
    snap_endpoints(lines, config)
    close_gaps(lines, config)
    pieces = split_at_junctions(lines, config)
    walls: list[PlanWall] = []
    for ln, t0, t1 in pieces:
        overlaps = [
            (_overlap(_face_interval(f, ln), t0, t1), f.frames, k) for k, (f, _) in enumerate(ln.members)
        ]
        best = max(overlaps)
        face = ln.members[best[2]][0]
        wall = PlanWall(
            0,
            ln.point(t0),
            ln.point(t1),
            floor,
            ceiling,
            _piece_thickness(ln.members, ln, t0, t1, config),
            face,
            int(sum(f.frames for f, _ in ln.members)),
        )
        items = []
        for f, _ in ln.members:
            for box in openings.get(f.id, []):
                ends = f.anchor + np.outer([box.s0, box.s1], f.direction)
                a = np.sort(ends @ ln.u)
                a0, a1 = max(a[0], t0), min(a[1], t1)
                if a1 - a0 >= config["opening_min_width_m"] - SIZE_TOL_M:
                    kind, z0, z1 = classify(box, floor, floor_sigma, ceiling, config)
                    items.append((kind, a0, a1, z0, z1, box.votes))
        for kind, a0, a1, z0, z1, votes in merge_openings(items):
            wall.openings.append(PlanOpening(0, 0, kind, ln.point(a0), ln.point(a1), z0, z1, votes))
        walls.append(wall)
    rooms = room_polygons(walls, config)  # from every piece: short ones still connect the graph
    walls = [w for w in walls if w.length >= config["min_wall_length_m"]]
    for k, w in enumerate(walls, 1):
        w.id = k
        for o in w.openings:
            o.wall = k
    for k, o in enumerate((o for w in walls for o in w.openings), 1):
        o.id = k
    return FloorPlan(walls, rooms, floor, ceiling)


def unify_vertices(walls: list[PlanWall], tol: float = _NODE_TOL_M) -> None:
    """Give wall endpoints closer than tol one common position (in place), so the wall graph is connected
    exactly where walls meet (corners and T-junctions computed separately differ by rounding)."""
    if not walls:
        return
    pts = np.array([p for w in walls for p in (w.start, w.end)])
    rep = np.arange(len(pts))
    for i in range(len(pts)):
        if rep[i] == i:
            close = np.flatnonzero(
                (np.linalg.norm(pts - pts[i], axis=1) < tol) & (rep == np.arange(len(pts)))
            )
            rep[close] = i
    means = {r: pts[rep == r].mean(axis=0) for r in np.unique(rep)}
    for i, w in enumerate(walls):
        w.start, w.end = means[rep[2 * i]].copy(), means[rep[2 * i + 1]].copy()


def _free_ends(segs: list[LineString]) -> list[tuple[int, int]]:
    """(segment, end) of the endpoints that touch no other segment."""
    out = []
    for i, seg in enumerate(segs):
        for end in (0, 1):
            p = Point(seg.coords[-end])
            if all(p.distance(o) > _NODE_TOL_M for j, o in enumerate(segs) if j != i):
                out.append((i, end))
    return out


def _first_hit(
    p: np.ndarray, u: np.ndarray, segs: list[LineString], own: int, reach: float
) -> np.ndarray | None:
    """Where the ray from p along u first meets another segment within `reach`, else None."""
    ray = LineString([p, p + u * reach])
    best, best_d = None, np.inf
    for j, seg in enumerate(segs):
        if j == own or not ray.intersects(seg):
            continue
        x = ray.intersection(seg)
        for q in getattr(x, "geoms", [x]):
            c = np.asarray(q.coords)  # a point, or a collinear overlap's ends
            d = np.linalg.norm(c - p, axis=1)
            k = int(np.argmin(d))
            if _NODE_TOL_M < d[k] < best_d:
                best, best_d = c[k], float(d[k])
    return best


def room_connectors(walls: list[PlanWall], config: dict) -> list[LineString]:
    """Graph-only segments that close free wall ends bounded by observed walls (module docstring, 7):
    each free end joins the nearest of: a wall end within `snap_m`; a wall end ahead of it on its own line
    (a collinear wall, within `merge_offset_m` across) within `room_bridge_m`; the first wall its own line
    runs into within `room_bridge_m` (a T-junction whose stem stopped short, at a doorway by the corner).
    None that would cross a wall."""
    segs = [LineString([w.start, w.end]) for w in walls]
    sin_tol = np.sin(np.radians(config["parallel_tol_deg"]))
    out: list[LineString] = []
    for i, end in _free_ends(segs):
        a = walls[i]
        p, q = (a.end, a.start) if end else (a.start, a.end)
        u = (p - q) / max(a.length, 1e-9)  # outwards from the free end
        best, best_d = None, np.inf
        for j, b in enumerate(walls):
            if j == i:
                continue
            ub = (b.end - b.start) / max(b.length, 1e-9)
            collinear = abs(u[0] * ub[1] - u[1] * ub[0]) <= sin_tol
            for x in (b.start, b.end):
                v = x - p
                d = float(np.linalg.norm(v))
                along, across = float(v @ u), abs(float(u[0] * v[1] - u[1] * v[0]))
                ok = d <= config["snap_m"] or (
                    collinear and across <= config["merge_offset_m"] and 0 < along <= config["room_bridge_m"]
                )
                if ok and _NODE_TOL_M < d < best_d:
                    best, best_d = x, d
        hit = _first_hit(p, u, segs, i, config["room_bridge_m"])
        overshoot = 0.0
        if hit is not None and float(np.linalg.norm(hit - p)) < best_d:
            best, overshoot = hit, _NODE_TOL_M  # through the wall: the union then nodes the T exactly
        if best is None:
            continue
        v = (best - p) / np.linalg.norm(best - p)
        inner = LineString([p + v * _NODE_TOL_M, best - v * _NODE_TOL_M])  # ends on walls are no crossing
        if not any(inner.crosses(s) for s in segs):
            out.append(LineString([p, best + v * overshoot]))
    return out


def is_room(poly: Polygon, near_walls: BaseGeometry, config: dict) -> bool:
    """Whether a polygon of the wall graph is a room: large enough (`min_room_area_m2`), wide enough that a
    disc `min_room_width_m` across fits inside (slivers between nearly collinear walls, between a wall's two
    faces or inside its thickness have a large area but no width; a 0.8 m closet has both), and bounded by
    walls: at least `min_room_wall_share` of its perimeter lies on wall pieces (`near_walls`: their union,
    buffered by the node tolerance), the rest on graph-only connectors."""
    if poly.area < config["min_room_area_m2"]:
        return False
    if poly.buffer(-config["min_room_width_m"] / 2).is_empty:
        return False
    on_walls = poly.exterior.intersection(near_walls).length
    return on_walls >= config["min_room_wall_share"] * poly.exterior.length


def room_polygons(walls: list[PlanWall], config: dict) -> list[PlanRoom]:
    """Bounded faces of the wall graph, closed by `room_connectors`, that are rooms (`is_room`)."""
    if not walls:
        return []
    unify_vertices(walls)
    pieces = unary_union([LineString([w.start, w.end]) for w in walls])
    graph = unary_union([pieces, *room_connectors(walls, config)])
    near_walls = pieces.buffer(_NODE_TOL_M)
    rooms = []
    for poly in polygonize(graph):
        poly = Polygon(poly.exterior).simplify(0.01)
        if not is_room(poly, near_walls, config):
            continue
        if not poly.exterior.is_ccw:
            poly = Polygon(list(poly.exterior.coords)[::-1])
        rooms.append(PlanRoom(len(rooms) + 1, np.asarray(poly.exterior.coords)[:-1], float(poly.area)))
    return rooms
