"""Coverage planning: a drive on which every wall, floor, ceiling, object and opening is seen in some frame.

The drive of trajectory.py is checked cheaply before anything is rendered: from every frame's exact
pose, the rays of a coarse pixel grid (every `stride`-th pixel, a subset of the pixels the renderer
and ground_truth.Visibility use, so what the check sees the scan sees) go to one `cast_rays`. For
each element or opening still unseen, points sampled on it are tested for line of sight from
candidate camera positions: first along the planned path, then, if none sees it, from any reachable
free spot (a detour viewpoint added to its room's tour). The best candidate (most sample points in
sight, then the nearest) gets a Look: the robot stops there and aims the grid pixel nearest the
principal point at a visible sample. The drive is re-timed and checked again, for a few rounds;
whatever stays unseen is reported (a hand-made layout may hide something from every reachable spot).
"""

from __future__ import annotations

import cv2
import numpy as np
import open3d as o3d

from pipelines.synth.grid import robot_floor
from pipelines.synth.layout import Layout
from pipelines.synth.render import Renderer, world_rays
from pipelines.synth.scene import KIND_NAMES, SceneMesh
from pipelines.synth.trajectory import Look, Route, Trajectory, aim_offsets, drive, plan_route, room_at

_ROUNDS = 4
_SAMPLES = 48  # sample points per unseen element
_PATH_STEP = 12  # candidate positions every 12 dense path samples (24 cm)
_GRID_STEP = 6  # detour candidates every 6 grid cells (30 cm)
_MAX_TILT = np.radians(50.0)
_FRAME_CHUNK = 400


def coverage_stride(width: int) -> int:
    """Pixel stride of the coverage check: a multiple of 4 (the openings' sampling) for a ~40-column grid."""
    return 4 * max(1, round(width / 160))


class CoverageCheck:
    """What a drive sees on the coarse pixel grid, and line-of-sight tests for candidate viewpoints."""

    def __init__(self, renderer: Renderer, config: dict, floor_z: float = 0.0):
        """`floor_z`: z of the floor the robot drives on (grid.robot_floor)."""
        self.renderer, self.config, self.floor_z = renderer, config, floor_z
        cam = renderer.camera
        self.stride = coverage_stride(cam.width)
        grid = renderer.directions.reshape(cam.height, cam.width, 3)[:: self.stride, :: self.stride]
        self.directions = np.ascontiguousarray(grid.reshape(-1, 3))
        r = min(self.stride * round(cam.cy / self.stride), (cam.height - 1) // self.stride * self.stride)
        c = min(self.stride * round(cam.cx / self.stride), (cam.width - 1) // self.stride * self.stride)
        self.aim = aim_offsets(grid[r // self.stride, c // self.stride])
        self.n_elements = len(renderer.mesh.stuff)

    def seen(self, poses: np.ndarray) -> tuple[np.ndarray, set[int]]:
        """(E,) bool: elements hit by some grid ray of some pose; the ids of openings looked through."""
        seen = np.zeros(self.n_elements, bool)
        openings: set[int] = set()
        for k in range(0, len(poses), _FRAME_CHUNK):
            rays = np.concatenate([world_rays(self.directions, T) for T in poses[k : k + _FRAME_CHUNK]])
            hit = self.renderer.scene.cast_rays(o3d.core.Tensor.from_numpy(rays))
            t = hit["t_hit"].numpy()
            prim = hit["primitive_ids"].numpy()[np.isfinite(t)].astype(np.int64)
            seen[self.renderer.mesh.tri_element[prim]] = True
            openings.update(self.renderer.openings_crossed(rays, np.where(np.isfinite(t), t, 0)).tolist())
        return seen, openings

    def unseen(self, poses: np.ndarray) -> list[tuple[str, int]]:
        """("element", index) and ("opening", id) of everything no grid ray of any pose sees."""
        seen, openings = self.seen(poses)
        out = [("element", int(e)) for e in np.flatnonzero(~seen)]
        return out + [
            ("opening", int(o)) for o in np.unique(self.renderer.mesh.opening_ids) if o not in openings
        ]

    def in_sight(self, bases: np.ndarray, points: np.ndarray, element: int | None) -> np.ndarray:
        """(C, K) bool: sample point k is in sight of the camera of a robot at base c (C, 2) aimed at it.

        In sight: within the depth range and the tilt range, and the first surface on the way is the
        element itself (element None: an opening's hole, nothing on the way).
        """
        cfg = self.config
        to = points[:, :2].mean(0) - bases
        cam_xy = bases + cfg["camera_forward"] * to / np.maximum(
            np.linalg.norm(to, axis=1, keepdims=True), 1e-9
        )
        cams = np.column_stack([cam_xy, np.full(len(bases), self.floor_z + cfg["camera_height"])])
        d = points[None, :, :] - cams[:, None, :]  # (C, K, 3)
        dist = np.linalg.norm(d, axis=2)
        elevation = np.arctan2(d[..., 2], np.linalg.norm(d[..., :2], axis=2))
        rays = np.concatenate([np.broadcast_to(cams[:, None, :], d.shape), d], axis=2).reshape(-1, 6)
        hit = self.renderer.scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
        t = hit["t_hit"].numpy().reshape(dist.shape)
        if element is None:
            clear = t > 1 - 1e-3
        else:
            prim = np.minimum(hit["primitive_ids"].numpy(), len(self.renderer.mesh.tri_element) - 1)
            clear = np.isfinite(t) & (
                self.renderer.mesh.tri_element[prim.astype(np.int64)].reshape(t.shape) == element
            )
        return (
            clear
            & (dist > cfg["depth_min_m"] + 0.1)
            & (dist < 0.9 * cfg["depth_max_m"])
            & (np.abs(elevation) < _MAX_TILT)
        )


def element_samples(renderer: Renderer, element: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) points uniform on an element's surface."""
    mesh = renderer.mesh
    tris = mesh.triangles[mesh.tri_element == element]
    a, b, c = (mesh.vertices[tris[:, i]].astype(np.float64) for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    k = rng.choice(len(tris), n, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(n))[:, None], rng.random(n)[:, None]
    return (1 - r1) * a[k] + r1 * (1 - r2) * b[k] + r1 * r2 * c[k]


def opening_samples(renderer: Renderer, opening: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) points inside an opening's hole (its quad, 10 % in from the edges)."""
    mesh = renderer.mesh
    quad = mesh.opening_vertices[mesh.opening_triangles[mesh.opening_ids == opening].reshape(-1)][
        [0, 1, 2, 5]
    ]
    s, z = (rng.uniform(0.1, 0.9, (n, 1)) for _ in range(2))
    return quad[0] + s * (quad[1] - quad[0]) + z * (quad[3] - quad[0])


def plan_coverage(
    layout: Layout, renderer: Renderer, config: dict, seed: int
) -> tuple[Trajectory, dict[str, list[int]]]:
    """The drive with the looks that make everything seen, and what is still unseen (kind → ids).

    Looks are planned on the drive sampled at `fps` (frames = 0), where every look's hold yields a
    frame; a fixed `frames` count then samples the same drive (and the report checks those frames).
    """
    check = CoverageCheck(renderer, config, robot_floor(layout))
    planning = {**config, "frames": 0}
    rng = np.random.default_rng([seed, 3])
    mesh = renderer.mesh
    route = plan_route(layout, config, seed)
    looks: list[Look] = []
    extra: dict[int, list[np.ndarray]] = {}
    tried: dict[tuple[str, int], list[np.ndarray]] = {}
    for round_ in range(_ROUNDS + 1):
        traj = drive(route, looks, planning, seed, check.aim)
        unseen = check.unseen(traj.T_world_cam)
        if not unseen or round_ == _ROUNDS:
            break
        detours = False
        for target in unseen:
            kind, ident = target
            points = (
                element_samples(renderer, ident, _SAMPLES, rng)
                if kind == "element"
                else opening_samples(renderer, ident, _SAMPLES, rng)
            )
            element = ident if kind == "element" else None
            look, room = _best_look(check, route, layout, points, element, tried.setdefault(target, []))
            if look is None:
                continue
            looks.append(look)
            tried[target].append(np.asarray(look.anchor))
            if room is not None:
                extra.setdefault(room, []).append(np.asarray(look.anchor))
                detours = True
        if detours:
            route = plan_route(layout, config, seed, extra)
    if config["frames"]:
        traj = drive(route, looks, config, seed, check.aim)
        unseen = check.unseen(traj.T_world_cam)
    return traj, _report(mesh, unseen)


def _best_look(
    check: CoverageCheck,
    route: Route,
    layout: Layout,
    points: np.ndarray,
    element: int | None,
    tried: list[np.ndarray],
) -> tuple[Look | None, int | None]:
    """The best look at the points from the path, else from a detour (then also its room id)."""
    path = route.dense[::_PATH_STEP]
    look = _look_from(check, path, points, element, tried)
    if look is not None:
        return look, None
    grid, ok = route.grid, route.ok
    _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
    col, row = np.round(grid.to_px(route.dense)).astype(int).T
    reachable = np.isin(labels, np.unique(labels[row, col])) & ok
    rr, cc = np.nonzero(reachable[::_GRID_STEP, ::_GRID_STEP])
    spots = grid.to_world(rr * _GRID_STEP, cc * _GRID_STEP)
    spots = spots[np.linalg.norm(spots - points[:, :2].mean(0), axis=1) < check.config["depth_max_m"]]
    rooms = [room_at(layout, grid, p) for p in spots]
    spots = spots[[r is not None for r in rooms]]
    look = _look_from(check, spots, points, element, tried)
    if look is None:
        return None, None
    return look, room_at(layout, grid, np.asarray(look.anchor))


def _look_from(
    check: CoverageCheck, bases: np.ndarray, points: np.ndarray, element: int | None, tried: list[np.ndarray]
) -> Look | None:
    """A look from the candidate base with the most points in sight (ties: the nearest), or None."""
    if tried and len(bases):
        near = np.min(np.linalg.norm(bases[:, None] - np.asarray(tried)[None], axis=2), axis=1) < 0.3
        bases = bases[~near]
    if not len(bases):
        return None
    sight = check.in_sight(bases, points, element)
    score = sight.sum(1) - 1e-3 * np.linalg.norm(bases - points[:, :2].mean(0), axis=1)
    best = int(np.argmax(score))
    if not sight[best].any():
        return None
    visible = points[sight[best]]
    aim = visible[np.argmin(np.linalg.norm(visible - visible.mean(0), axis=1))]
    return Look(tuple(bases[best].tolist()), tuple(aim.tolist()))


def _report(mesh: SceneMesh, unseen: list[tuple[str, int]]) -> dict[str, list[int]]:
    """Unseen targets by kind (walls, floors, ceilings, objects, openings) with their layout ids."""
    out: dict[str, list[int]] = {}
    for kind, ident in unseen:
        name = "openings" if kind == "opening" else KIND_NAMES[int(mesh.stuff[ident])] + "s"
        out.setdefault(name, []).append(ident if kind == "opening" else int(mesh.ref[ident]))
    return out
