"""The robot's drive through a layout: a smooth path through every room, and the camera on a pan-tilt unit.

Every room the robot can enter gets a viewpoint (its most open spot; large rooms two): the robot keeps
to the first room's floor level and to the largest connected part of the free space, so a room behind
a step or too narrow for it is only seen through its openings. Rooms are visited depth-first over the
doors and passages, and the path goes through the centre of each one it crosses: shortest paths on the
free-space grid (cost rising near obstacles) join the waypoints, a smoothing spline through them is
driven at constant speed, and at some viewpoints the robot turns 360° in place. The base heads
along the path; the camera, `camera_height` above the floor and `camera_forward` ahead of the base
centre, pans in slow sweeps (to see the walls it drives along) and tilts `camera_pitch_deg` ±
`tilt_deg` (floor to ceiling). *Looks* (planned by coverage.py) stop the robot at a point of the path,
turn the pan-tilt unit to a target, hold it for 1.5 frame intervals and turn back.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.interpolate import splev, splprep
from scipy.ndimage import gaussian_filter1d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from pipelines.errors import BadInputError
from pipelines.synth.grid import Grid, robot_floor
from pipelines.synth.layout import PASSABLE_KINDS, Layout

_RES = 0.05
_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # base x fwd, y left, z up


@dataclass
class Trajectory:
    """Per frame: timestamp (s), base pose (x, y, yaw), camera mount T_base_cam and T_world_cam."""

    timestamps: np.ndarray
    base: np.ndarray  # (N, 3)
    T_base_cam: np.ndarray  # (N, 4, 4)
    T_world_cam: np.ndarray  # (N, 4, 4)

    def __len__(self) -> int:
        return len(self.timestamps)


@dataclass
class Route:
    """The planned path before timing: dense 2 cm samples (M, 2), where the spins are (arc length, m),
    the free-space grid it was planned on (`ok`: where the robot's centre may be) and the z of the floor
    the robot drives on (grid.robot_floor)."""

    dense: np.ndarray
    spin_s: np.ndarray
    grid: Grid
    ok: np.ndarray
    floor_z: float


@dataclass(frozen=True)
class Look:
    """Stop where the path passes nearest `anchor` (x, y) and aim the camera at `target` (x, y, z)."""

    anchor: tuple[float, float]
    target: tuple[float, float, float]


def plan_trajectory(layout: Layout, config: dict, seed: int) -> Trajectory:
    """The ground-truth camera trajectory of a layout without coverage looks (see the module docstring)."""
    return drive(plan_route(layout, config, seed), (), config, seed)


def plan_route(
    layout: Layout, config: dict, seed: int, extra: dict[int, list[np.ndarray]] | None = None
) -> Route:
    """The path through every room's viewpoints (plus `extra` ones: room id → points) and the spins.

    Rooms the robot cannot enter (a step, grid.on_robot_floor; or too narrow for its radius) get no
    viewpoint: they are seen through their openings from the others."""
    grid = Grid.around(layout, _RES)
    floor = robot_floor(layout)
    clearance = grid.clearance(grid.free_space(layout, max_object_bottom=floor + config["camera_height"]))
    ok = _reachable(clearance > config["robot_radius"])
    rooms = _viewpoints(layout, grid, ok, clearance)
    if not rooms:
        raise BadInputError(
            None,
            f"layout {layout.name!r}: no room has space for a robot of radius {config['robot_radius']} m",
        )
    for room, points in (extra or {}).items():
        rooms.setdefault(room, []).extend(points)
    waypoints, spins = _tour(layout, grid, rooms, config, np.random.default_rng([seed, 1]))
    path = _route(grid, ok, clearance, waypoints)
    dense, spin_s = _smooth(path, grid, clearance, config["robot_radius"], [waypoints[i] for i in spins])
    return Route(dense, spin_s, grid, ok, floor)


def _reachable(ok: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of the free space: where the robot drives. A room inside another
    part (a closet behind a door narrower than the robot) gets no viewpoint, never one it cannot reach."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ok.astype(np.uint8), connectivity=8)
    if n < 2:
        return ok
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _viewpoints(
    layout: Layout, grid: Grid, ok: np.ndarray, clearance: np.ndarray
) -> dict[int, list[np.ndarray]]:
    """Room id → its viewpoints: the most open free spot, plus a far second one in large rooms. A room
    gets none unless the robot fits wholly inside it somewhere (a free spot whose nearest obstacle lies
    in the room itself): a closet narrower than the robot has none, though the robot reaches into its
    doorway."""
    out = {}
    for room in layout.rooms:
        mask = grid.polygon_mask(np.asarray(room.polygon))
        inside = mask & ok
        if not (inside & (grid.clearance(mask & (clearance > 0)) >= clearance - 1e-4)).any():
            continue
        score = np.where(inside, clearance, -1)
        r, c = np.unravel_index(np.argmax(score), score.shape)
        points = [grid.to_world(np.array(r), np.array(c))]
        area = inside.sum() * _RES**2
        if area > 10.0:
            rr, cc = np.nonzero(inside & (clearance > 0.6))
            if len(rr):
                far = np.hypot(rr - r, cc - c)
                k = int(np.argmax(far))
                if far[k] * _RES > 1.5:
                    points.append(grid.to_world(rr[k], cc[k]))
        out[room.id] = points
    return out


def room_at(layout: Layout, grid: Grid, p: np.ndarray) -> int | None:
    """The id of the room whose floor holds the point (x, y), or None."""
    col, row = np.round(grid.to_px(p)).astype(int)
    for room in layout.rooms:
        if grid.polygon_mask(np.asarray(room.polygon))[row, col]:
            return room.id
    return None


def _tour(
    layout: Layout,
    grid: Grid,
    rooms: dict[int, list[np.ndarray]],
    config: dict,
    rng: np.random.Generator,
) -> tuple[list[np.ndarray], list[int]]:
    """Waypoints (viewpoints in depth-first room order, door centres between) and which ones spin."""
    doors: dict[tuple[int, int], np.ndarray] = {}
    for wall, op in layout.openings:
        if op.kind not in PASSABLE_KINDS:
            continue
        a, b = np.asarray(wall.start), np.asarray(wall.end)
        u = (b - a) / wall.length
        centre = a + u * (op.along[0] + op.along[1]) / 2
        n = np.array([-u[1], u[0]]) * (wall.thickness / 2 + 0.2)
        ra, rb = room_at(layout, grid, centre + n), room_at(layout, grid, centre - n)
        if ra is not None and rb is not None and ra != rb:
            doors.setdefault((ra, rb), centre)
            doors.setdefault((rb, ra), centre)
    start = max(rooms, key=lambda i: len(rooms[i]))
    order, stack, seen = [], [start], set()
    while stack:
        room = stack.pop()
        if room in seen:
            continue
        seen.add(room)
        order.append(room)
        stack += [b for (a, b) in doors if a == room and b not in seen and b in rooms][::-1]
    order += [r for r in rooms if r not in seen]  # rooms without a door we know of: still visit them
    waypoints, spins = [], []
    for k, room in enumerate(order):
        if k and (order[k - 1], room) in doors:
            waypoints.append(doors[(order[k - 1], room)])
        for j, p in enumerate(rooms[room]):
            if j == 0 and (k == 0 or rng.random() < config["spin_probability"]):
                spins.append(len(waypoints))
            waypoints.append(p)
    return waypoints, spins


def _route(grid: Grid, ok: np.ndarray, clearance: np.ndarray, waypoints: list[np.ndarray]) -> np.ndarray:
    """Shortest grid paths between consecutive waypoints, cost rising within 0.8 m of obstacles."""
    h, w = ok.shape
    idx = np.full(ok.shape, -1, np.int64)
    idx[ok] = np.arange(ok.sum())
    rows, cols, vals = [], [], []
    cost = 1.0 + 3.0 * np.clip(0.8 - clearance, 0, None)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = ok[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
        b = ok[max(0, dr) :, max(0, dc) : w + min(0, dc) or None][: a.shape[0], : a.shape[1]]
        src = idx[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
        dst = idx[max(0, dr) :, max(0, dc) : w + min(0, dc) or None][: a.shape[0], : a.shape[1]]
        csrc = cost[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
        m = a & b
        rows.append(src[m])
        cols.append(dst[m])
        vals.append(np.hypot(dr, dc) * csrc[m])
    n = int(ok.sum())
    graph = coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    rr, cc = np.nonzero(ok)

    def node(p: np.ndarray) -> int:
        col, row = grid.to_px(p)
        return int(idx[rr, cc][np.argmin(np.hypot(rr - row, cc - col))])

    nodes = [node(p) for p in waypoints]
    pieces = [grid.to_world(rr[nodes[:1]], cc[nodes[:1]])]
    for a, b in itertools.pairwise(nodes):
        _, pred = dijkstra(graph, directed=False, indices=a, return_predecessors=True)
        chain = [b]
        while chain[-1] != a and pred[chain[-1]] >= 0:
            chain.append(pred[chain[-1]])
        chain = chain[::-1][1:]
        pieces.append(grid.to_world(rr[chain], cc[chain]))
    return np.concatenate(pieces)


def _smooth(
    path: np.ndarray, grid: Grid, clearance: np.ndarray, radius: float, spin_points: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """A dense (2 cm) smooth path keeping ≥ 0.8 robot radii of clearance, and the arc length of each spin."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    path = path[keep]
    if len(path) < 4:
        path = np.vstack([path, path[-1] + np.array([[0.3, 0.0], [0.3, 0.3], [0.0, 0.3]])])
    simple = cv2.approxPolyDP(path.astype(np.float32).reshape(-1, 1, 2), 0.05, False).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(simple, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    knots = np.interp(np.arange(0.0, s[-1], 0.2), s, np.arange(len(simple)))
    pts = np.array([np.interp(knots, np.arange(len(simple)), simple[:, i]) for i in range(2)])
    for smoothing in (0.02, 0.005, 0.001, 0.0):
        tck, _ = splprep(pts, s=smoothing * pts.shape[1], k=min(3, pts.shape[1] - 1))
        dense = np.array(splev(np.linspace(0, 1, max(int(s[-1] / 0.005), 10)), tck)).T
        step = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(step)])
        dense = np.array([np.interp(np.arange(0, arc[-1], 0.02), arc, dense[:, i]) for i in range(2)]).T
        col, row = np.round(grid.to_px(dense)).astype(int).T
        if (clearance[row, col] >= 0.8 * radius).all():
            break
    spin_s = np.array([np.argmin(np.linalg.norm(dense - p, axis=1)) * 0.02 for p in spin_points])
    return dense, spin_s


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _rot_z(a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about z."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def _rot_y(a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about y."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 2, 0], R[:, 2, 2], R[:, 1, 1] = c, s, -s, c, 1.0
    return R


def aim_offsets(camera_rays: np.ndarray) -> tuple[float, float]:
    """(pan, tilt) offsets (rad) that put a target on the pixel of camera ray (x, y, 1) instead of the
    optical axis: the axis turns left by atan x and up by atan y."""
    return float(np.arctan(camera_rays[0])), float(np.arctan(camera_rays[1]))


def drive(
    route: Route,
    looks: tuple[Look, ...] | list[Look],
    config: dict,
    seed: int,
    aim: tuple[float, float] = (0.0, 0.0),
) -> Trajectory:
    """Time-sample the drive: constant speed, smooth-stepped 360° spins, looks, pan sweeps and tilt.

    Spins and looks are stops: the clock runs on while the base stands still. A look turns the pan-tilt
    unit (at spin_rate_deg) to its target, offset by `aim` (see aim_offsets), holds it for 1.5 frame
    intervals (at least one frame is taken there when frames = 0) and turns back.
    """
    dense, rng = route.dense, np.random.default_rng([seed, 2])
    speed, rate = config["speed"], np.radians(config["spin_rate_deg"])
    tangent = np.gradient(dense, axis=0)
    heading = gaussian_filter1d(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0])), 15, mode="nearest")
    look_i = np.array([np.argmin(np.linalg.norm(dense - lk.anchor, axis=1)) for lk in looks], int)
    # each stop: (arc length, duration, spin?, pan, tilt); a spin turns the base by 2π
    stops = [(s, 2 * np.pi / rate, True, 0.0, 0.0) for s in route.spin_s]
    hold = 1.5 / config["fps"]
    forward = config["camera_forward"]
    for lk, i in zip(looks, look_i, strict=True):
        base = dense[i]
        d = np.asarray(lk.target[:2]) - base
        camera = base + forward * d / max(float(np.linalg.norm(d)), 1e-9)
        rel = np.asarray(lk.target) - [*camera, route.floor_z + config["camera_height"]]
        # wrapped by synth's own rule on purpose: pipelines/synth/__init__.py
        pan = np.angle(np.exp(1j * (np.arctan2(rel[1], rel[0]) - heading[i]))) + aim[0]
        tilt = np.arctan2(rel[2], np.hypot(rel[0], rel[1])) + aim[1]
        turn = max(abs(pan), abs(tilt - np.radians(config["camera_pitch_deg"]))) / rate + 0.5
        stops.append((i * 0.02, 2 * turn + hold, False, pan, tilt))
    stops.sort(key=lambda st: st[0])
    duration = np.array([st[1] for st in stops])
    starts = np.array([st[0] for st in stops]) / speed + np.concatenate([[0.0], np.cumsum(duration)[:-1]])
    total = len(dense) * 0.02 / speed + duration.sum()
    n = config["frames"] or max(int(total * config["fps"]), 2)
    t = np.linspace(0.0, total, n)
    into = np.clip(t[:, None] - starts[None, :], 0, duration[None, :])  # (n, stops) time spent in each stop
    s = np.clip((t - into.sum(1)) * speed, 0, (len(dense) - 1) * 0.02)
    i = np.clip(s / 0.02, 0, len(dense) - 1)
    xy = np.array([np.interp(i, np.arange(len(dense)), dense[:, j]) for j in range(2)]).T
    yaw = np.interp(i, np.arange(len(dense)), heading)
    phase = rng.uniform(0, 2 * np.pi, 3)
    envelope = np.clip(np.sin(2 * np.pi * t / 23.0 + phase[0]), 0, 1) ** 2
    pan = np.radians(config["sweep_deg"]) * np.sin(2 * np.pi * t / 7.0 + phase[1]) * envelope
    tilt = np.radians(
        config["camera_pitch_deg"] + config["tilt_deg"] * np.sin(2 * np.pi * t / 11.0 + phase[2])
    )
    for k, (_, dur, spin, look_pan, look_tilt) in enumerate(stops):
        if spin:
            yaw += 2 * np.pi * _smoothstep(into[:, k] / dur)
            continue
        turn = (dur - hold) / 2
        w = _smoothstep(into[:, k] / turn) - _smoothstep((into[:, k] - turn - hold) / turn)
        pan = (1 - w) * pan + w * look_pan
        tilt = (1 - w) * tilt + w * look_tilt
    R_base_cam = _rot_z(pan) @ _rot_y(-tilt) @ _R_OPTICAL
    T_base_cam = np.tile(np.eye(4), (n, 1, 1))
    T_base_cam[:, :3, :3] = R_base_cam
    T_base_cam[:, :3, 3] = [forward, 0.0, config["camera_height"]]
    T_world_base = np.tile(np.eye(4), (n, 1, 1))
    T_world_base[:, :3, :3] = _rot_z(yaw)
    T_world_base[:, :2, 3] = xy
    T_world_base[:, 2, 3] = route.floor_z
    return Trajectory(t, np.column_stack([xy, yaw]), T_base_cam, T_world_base @ T_base_cam)
