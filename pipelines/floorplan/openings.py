"""Doors and windows (issue item 6): see-through votes cast onto each wall face, fused over frames.

Every sample ray of a frame that meets a face's plane inside its known extent votes in the face's (s, z)
grid: *surface* when the measured depth is at the plane, *hole* when it lies more than
`opening_margin_m` plus `opening_pose_sigmas` σ behind it across the plane (an open door, the next room; σ:
where the frame's pose error and the face's may put the point, `across_plane_sigma`) or is invalid while
the plane is in range and seen at a moderate incidence (glass, outside), no known wall crosses the ray in
front of the plane (`first_wall_hit`), and every valid depth around it lies behind the plane too (a
dropout next to valid depth at or in front of the plane is the sensor failing on a dark or shiny wall or
an occluder, not a hole; invalid depth in the image's never-valid border is outside the sensor's field of
view); a depth in front (an occluder) does not vote. At the end, cells with enough votes and a large hole
share are cleaned (morphological open and close), the rectangle fitted into each connected component is
an opening on the wall, and each is a door when its bottom reaches the floor within the floor's
uncertainty and free space was seen through it at floor level, else a window (`classify`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.core.pose_uncertainty import point_jacobian_pose
from pipelines.floorplan.fusion import WallFace


@dataclass
class OpeningBox:
    """An opening on a face: [s0, s1] along it (from its anchor) and [z0, z1]."""

    s0: float
    s1: float
    z0: float
    z1: float
    votes: int
    open_top: bool = False  # nothing but unobserved cells above it, up to the top of the grid
    z_low: float = float("nan")  # its bottom moved down through undecided cells to observed wall
    open_bottom: bool = False  # nothing but unobserved cells below it, down to the bottom of the grid
    floor_votes: int = 0  # hole votes through it whose depth reached floor level beyond the wall


FLOOR_SEEN = 2  # the vote grid's third channel, after surface (0) and hole (1)


class VoteGrid:
    """Vote counts on a face's (s, z) cells, growing with the face: surface, hole, and the hole votes whose
    depth reached floor level beyond the wall (free space through a doorway)."""

    def __init__(self, cell: float):
        self.cell = cell
        self.origin = np.zeros(2, dtype=int)
        self.counts = np.zeros((3, 0, 0), dtype=np.int32)

    def _cover(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Grow the grid (in place) so that cells lo … hi − 1 exist."""
        if self.counts.size:
            hi_old = self.origin + self.counts.shape[1:]
            if np.all(lo >= self.origin) and np.all(hi <= hi_old):
                return
            lo, hi = np.minimum(lo, self.origin), np.maximum(hi, hi_old)
        grown = np.zeros((len(self.counts), *(hi - lo)), dtype=np.int32)
        o = self.origin - lo
        grown[:, o[0] : o[0] + self.counts.shape[1], o[1] : o[1] + self.counts.shape[2]] = self.counts
        self.counts, self.origin = grown, lo

    def add(
        self, s: np.ndarray, z: np.ndarray, hole: np.ndarray, floor_seen: np.ndarray | None = None
    ) -> None:
        """Count votes at (s, z): hole or surface, and `floor_seen` (a subset of the holes) once more."""
        if not len(s):
            return
        ij = np.floor(np.stack([s, z]) / self.cell).astype(int)
        self._cover(ij.min(axis=1), ij.max(axis=1) + 1)
        ij -= self.origin[:, None]
        channel = hole.astype(int)
        if floor_seen is not None:
            channel = np.concatenate([channel, np.full(int(floor_seen.sum()), FLOOR_SEEN)])
            ij = np.concatenate([ij, ij[:, floor_seen]], axis=1)
        flat = np.ravel_multi_index((channel, ij[0], ij[1]), self.counts.shape)
        self.counts += (
            np.bincount(flat, minlength=self.counts.size).reshape(self.counts.shape).astype(np.int32)
        )

    def absorb(self, other: VoteGrid, shift_m: float) -> None:
        """Add the votes of another face's grid whose s origin lies `shift_m` along this face (same cell)."""
        if not other.counts.size:
            return
        lo = other.origin + np.array([round(shift_m / self.cell), 0])
        hi = lo + other.counts.shape[1:]
        self._cover(lo, hi)
        o = lo - self.origin
        self.counts[:, o[0] : o[0] + other.counts.shape[1], o[1] : o[1] + other.counts.shape[2]] += (
            other.counts
        )


# Sizes are compared with the minimums to 1 µm: an opening exactly the minimum wide (8 cells of 5 cm) must
# not come and go with the rounding of its ends' coordinates (it did between a world and the same world
# turned by 37°).
SIZE_TOL_M = 1e-6
_FOV_MIN_VALID = 0.05  # image rows/columns at the border with less valid depth are outside the sensor's view


def _border_runs(empty: np.ndarray) -> np.ndarray:
    """The leading and trailing runs of True of a 1D mask (all of it when it is all True)."""
    keep = np.flatnonzero(~empty)
    out = np.ones_like(empty)
    if len(keep):
        out[keep[0] : keep[-1] + 1] = False
    return out


def nearest_around(depth: np.ndarray, size: int = 7) -> np.ndarray:
    """Per sample of the (h, w) depth grid, the depth up to which its neighbourhood is known to be empty:
    the nearest valid depth in a size × size window (inf where there is none), 0 in the frame's dead border.
    Invalid depth next to something close (below the sensor's range) is not a hole in a wall behind it; nor
    is invalid depth in the rows and columns along the image border that hold (almost) no valid depth
    (< _FOV_MIN_VALID): they lie outside the depth sensor's field of view and measured nothing (the 7-Scenes
    Kinect frames have a 20–43 pixel border that is never valid, 18 % of the image)."""
    valid = np.isfinite(depth) & (depth > 0)
    near = cv2.erode(np.where(valid, depth, np.inf).astype(np.float32), np.ones((size, size), np.uint8))
    near[_border_runs(valid.mean(axis=1) < _FOV_MIN_VALID)] = 0.0
    near[:, _border_runs(valid.mean(axis=0) < _FOV_MIN_VALID)] = 0.0
    return near


def cast_votes(
    face: WallFace,
    rays_w: np.ndarray,
    ray_norm: np.ndarray,
    centre: np.ndarray,
    depth: np.ndarray,
    near: np.ndarray,
    first_hit: np.ndarray,
    z_bounds: tuple[float, float],
    config: dict,
    cov_pose: np.ndarray | None = None,
) -> None:
    """Vote with one frame's sample rays (N, 3 world directions of z = 1 camera rays) and their lengths
    (N,), raw depths (N,) and nearest depths around each sample (N,, from nearest_around). A ray through
    the plane whose depth ends beyond it at most `door_free_height_m` above the floor (z_bounds[0]) also
    votes floor seen: the floor of the next room, or things on it, seen through a doorway. `cov_pose`: the
    frame's 6×6 pose covariance (None: exact), which widens what counts as behind the plane
    (`across_plane_sigma`)."""
    n, d = face.normal, face.mean[2]
    denom = rays_w @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (d - n @ centre) / denom
    cos_inc = -denom / ray_norm
    ok = (denom < 0) & (t > config["min_depth_m"]) & (t < config["max_depth_m"])
    if not ok.any():
        return
    idx = np.flatnonzero(ok)
    x = centre + t[idx, None] * rays_w[idx]
    s = face.along(x)
    reach = config["opening_reach_m"]
    inside = (
        (s > face.s_range[0] - reach)
        & (s < face.s_range[1] + reach)
        & (x[:, 2] > z_bounds[0])
        & (x[:, 2] < z_bounds[1])
    )
    idx, s, x = idx[inside], s[inside], x[inside]
    D, tt = depth[idx], t[idx]
    margin = config["opening_margin_m"]
    valid = np.isfinite(D) & (D > 0)
    z_seen = centre[2] + D * rays_w[idx, 2]
    band = config["level_band_m"]
    level = (z_seen < z_bounds[0] + band) | (z_seen > z_bounds[1] - band)
    surface = valid & (np.abs(D - tt) < margin) & ~level
    depth_behind = np.where(valid, (D - tt) * -denom[idx], -np.inf)
    beyond = np.flatnonzero(depth_behind > margin)  # the only rays whose σ matters
    # free space at floor level through the plane (a doorway): the floor or things on it, far behind
    floor_seen = np.zeros(len(idx), bool)
    floor_seen[beyond] = z_seen[beyond] < z_bounds[0] + config["door_free_height_m"]
    sigma = across_plane_sigma(
        D[beyond, None] * rays_w[idx[beyond]], n, cov_pose, float(face.local_cov[2, 2])
    )
    behind = np.zeros(len(idx), bool)
    behind[beyond] = depth_behind[beyond] > margin + config["opening_pose_sigmas"] * sigma
    behind |= floor_seen
    glass = (
        ~valid
        & (cos_inc[idx] > np.cos(np.radians(config["opening_max_incidence_deg"])))
        & (near[idx] > tt + margin)
        & (first_hit[idx] > tt - margin)
    )
    vote = surface | behind | glass
    face.votes.add(s[vote], x[vote, 2], (behind | glass)[vote], floor_seen[vote])


def across_plane_sigma(
    offsets: np.ndarray, n: np.ndarray, cov_pose: np.ndarray | None, face_var: float
) -> np.ndarray:
    """Std (m) of where points seen at `offsets` (N, 3, world vectors from the camera) lie across a plane
    of normal n: the frame's pose error moves each by δt + δφ × a (its across-plane part n·δt + (a × n)·δφ,
    a lever arm that grows with the range) and the plane itself is placed to within its offset variance. A
    point near a corner of the room, turned by a few degrees of heading error, lands behind the wall next to
    it: without this it voted a hole there."""
    if cov_pose is None:
        return np.full(len(offsets), np.sqrt(face_var))
    across = n @ point_jacobian_pose(np.eye(4), offsets)  # (N, 6): ∂(n·p)/∂ξ, the offsets in world axes
    return np.sqrt(np.einsum("ij,jk,ik->i", across, cov_pose, across) + face_var)


def first_wall_hit(
    faces: Iterable[WallFace], rays_w: np.ndarray, centre: np.ndarray, rows: np.ndarray, max_depth_m: float
) -> np.ndarray:
    """Per ray (world directions of z = 1 camera rays), the depth at which it first crosses a known wall
    face inside the face's seen extent within `max_depth_m`, for the rays selected by `rows` (inf
    elsewhere and where it crosses none). Invalid depth behind a wall that stands in front of a plane is
    that wall, too close to the sensor or seen at grazing incidence, not glass in the plane."""
    out = np.full(len(rays_w), np.inf)
    r = rays_w[rows]
    reach = np.linalg.norm(r, axis=1).max(initial=0.0) * max_depth_m  # no ray is followed further
    near = [f for f in faces if np.hypot(*(f.anchor - centre[:2])) - np.abs(f.s_range).max() <= reach]
    if not len(r) or not near:
        return out
    n = np.array([f.normal for f in near])  # (F, 3)
    d = np.array([f.mean[2] for f in near])
    u = n[:, [1, 0]] * np.array([-1.0, 1.0])  # along each face, e_z × n
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    s_range, z_range = np.array([f.s_range for f in near]), np.array([f.z_range for f in near])
    denom = r @ n.T  # (R, F)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (d - n @ centre) / denom
    x = centre + t[..., None] * r[:, None, :]
    s = np.einsum("rfk,fk->rf", x[..., :2] - np.array([f.anchor for f in near]), u)
    hit = (t > 0) & (s > s_range[:, 0]) & (s < s_range[:, 1])
    hit &= (x[..., 2] > z_range[:, 0]) & (x[..., 2] < z_range[:, 1])
    best = np.where(hit, t, np.inf).min(axis=1)
    out[rows] = best
    return out


_STOP_SURFACE_SHARE = 0.25  # an opening grows over a line of cells unless this share of it is wall surface


def _grow_up(surface: np.ndarray, z_top: int, rows: slice) -> int:
    """First column at or above z_top whose cells in `rows` are wall surface (share ≥ _STOP_SURFACE_SHARE),
    the grid's height when none is: the opening continues through cells no ray ever decided."""
    share = surface[rows, z_top:].mean(axis=0)
    stop = np.flatnonzero(share >= _STOP_SURFACE_SHARE)
    return z_top + int(stop[0]) if len(stop) else surface.shape[1]


def _grow_down(surface: np.ndarray, z_bottom: int, rows: slice) -> int:
    """_grow_up downwards: the column just above the first column of wall surface below z_bottom, 0 when
    there is none (the lower part of a narrow door is often unseen at grazing angles or behind furniture)."""
    width = surface.shape[1]
    return width - _grow_up(surface[:, ::-1], width - z_bottom, rows)


def largest_rectangle(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(i0, i1, j0, j1), ends exclusive, of the largest all-true axis-aligned rectangle of a 2D boolean mask
    (the histogram-stack algorithm, O(size)); all zeros when the mask is empty."""
    best = (0, 0, 0, 0, 0)  # area, i0, i1, j0, j1
    heights = [0] * mask.shape[1]
    for i, row in enumerate(mask.tolist()):
        heights = [h + 1 if v else 0 for h, v in zip(heights, row, strict=True)]
        stack: list[tuple[int, int]] = []  # (first column, height), heights increasing
        for j, h in enumerate([*heights, 0]):
            start = j
            while stack and stack[-1][1] >= h:
                start, top = stack.pop()
                if top * (j - start) > best[0]:
                    best = (top * (j - start), i - top + 1, i + 1, start, j)
            stack.append((start, h))
    return best[1:]


def _fit_rectangle(comp: np.ndarray, surface: np.ndarray) -> tuple[int, int, int, int]:
    """The component's rectangle: its largest inscribed rectangle, each side then moved out over the next row
    or column of cells while that line holds cells of the component and less than _STOP_SURFACE_SHARE of
    observed wall surface (ragged edges, cells no ray decided: unobserved is not wall), the line with the
    most component cells first."""
    i0, i1, j0, j1 = largest_rectangle(comp)
    while True:
        lines = [
            (i0 > 0, np.s_[i0 - 1, j0:j1], (-1, 0, 0, 0)),
            (i1 < comp.shape[0], np.s_[i1, j0:j1], (0, 1, 0, 0)),
            (j0 > 0, np.s_[i0:i1, j0 - 1], (0, 0, -1, 0)),
            (j1 < comp.shape[1], np.s_[i0:i1, j1], (0, 0, 0, 1)),
        ]
        ok = [
            (comp[sl].mean(), step)
            for inside, sl, step in lines
            if inside and comp[sl].any() and surface[sl].mean() < _STOP_SURFACE_SHARE
        ]
        if not ok:
            return i0, i1, j0, j1
        step = max(ok)[1]
        i0, i1, j0, j1 = i0 + step[0], i1 + step[1], j0 + step[2], j1 + step[3]


def extract_openings(grid: VoteGrid, floor: float, config: dict) -> list[OpeningBox]:
    """Rectangles of the cleaned hole cells of a face's grid. Each connected component becomes the
    rectangle fitted into it (_fit_rectangle), not its bounding box: a hole in a wall is a rectangle, but a
    component is often an opening plus the floor or ceiling seen through it at wide angles, or an irregular
    dropout region whose bounding box spans the wall. The camera often never sees the top of an opening (a
    window's head above a low camera's field of view), so an opening then extends upwards through
    undecided cells until the first row of observed wall surface (or to the ceiling, `open_top`), and
    downwards likewise (`z_low`, `open_bottom`). Surface in the cells within `level_band_m` of the `floor`
    is no wall: it is the floor at the wall's foot, voted before the floor height was known."""
    if grid.counts.size == 0:
        return []
    surf, hole, floor_seen = grid.counts
    total = surf + hole
    decided = total >= config["opening_min_votes"]
    holes = decided & (hole >= config["opening_hole_ratio"] * total)
    surface = decided & ~holes
    surface[:, : max(int(np.ceil((floor + config["level_band_m"]) / grid.cell)) - grid.origin[1], 0)] = False
    mask = holes.astype(np.uint8)
    k = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    c = grid.cell
    out = []
    for i in range(1, n):
        # stats are (x, y, w, h) in the array's (column = z, row = s) layout
        z_b, s_b, z_nb, s_nb = stats[i, :4]
        box = np.s_[s_b : s_b + s_nb, z_b : z_b + z_nb]
        i0, i1, j0, j1 = _fit_rectangle(labels[box] == i, surface[box])
        s_i, s_n, z_i, z_n = s_b + i0, i1 - i0, z_b + j0, j1 - j0
        rows = slice(s_i, s_i + s_n)
        top, low = _grow_up(surface, z_i + z_n, rows), _grow_down(surface, z_i, rows)
        s0, z0 = (grid.origin + np.array([s_i, z_i])) * c
        s1, z1 = s0 + s_n * c, (grid.origin[1] + top) * c
        if (
            s1 - s0 >= config["opening_min_width_m"] - SIZE_TOL_M
            and z1 - z0 >= config["opening_min_height_m"] - SIZE_TOL_M
        ):
            votes = int(hole[rows, z_i : z_i + z_n].sum())
            out.append(
                OpeningBox(
                    float(s0), float(s1), float(z0), float(z1), votes, top == surf.shape[1],
                    z_low=float((grid.origin[1] + low) * c), open_bottom=low == 0,
                    floor_votes=int(floor_seen[rows, low:top].sum()),
                )
            )  # fmt: skip
    return out


def classify(
    box: OpeningBox, floor: float, floor_sigma: float, ceiling: float, config: dict
) -> tuple[str, float, float]:
    """Kind and z range. A door when its bottom, moved down through cells no ray decided (`z_low`), lies
    within `door_floor_k` σ of the floor, σ² = floor_sigma² + cell²/12 (the floor height's spread and the
    grid's quantization), or no observed wall lies below it at all (`open_bottom`), and at least
    `opening_min_votes` rays through it saw free space at floor level beyond the wall (`floor_votes`); else
    a window, whose observed wall below stops it clearly above the floor. A door is extended to the floor,
    an opening with nothing observed above it to the ceiling."""
    z1 = ceiling if box.open_top else min(box.z1, ceiling)
    sigma = np.hypot(floor_sigma, config["opening_cell_m"] / np.sqrt(12.0))
    reaches_floor = box.open_bottom or box.z_low - floor <= config["door_floor_k"] * sigma
    if reaches_floor and box.floor_votes >= config["opening_min_votes"]:
        return "door", floor, z1
    return "window", box.z0, z1
