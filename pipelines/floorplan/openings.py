"""Doors and windows (issue item 6): see-through votes cast onto each wall face, fused over frames.

Every sample ray of a frame that meets a face's plane inside its known extent votes in the face's (s, z)
grid: *surface* when the measured depth is at the plane, *hole* when it lies more than
`opening_margin_m` behind it (an open door, the next room) or is invalid while the plane is in range and
seen at a moderate incidence (glass, outside); a depth in front (an occluder) does not vote. At the end,
cells with enough votes and a large hole share are cleaned (morphological open and close), their
connected components become rectangles on the wall, and each is a door when it reaches the floor,
else a window.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.floorplan.fusion import WallFace


@dataclass
class OpeningBox:
    """An opening on a face: [s0, s1] along it (from its anchor) and [z0, z1]."""

    s0: float
    s1: float
    z0: float
    z1: float
    votes: int


class VoteGrid:
    """Surface and hole vote counts on a face's (s, z) cells, growing with the face."""

    def __init__(self, cell: float):
        self.cell = cell
        self.origin = np.zeros(2, dtype=int)
        self.counts = np.zeros((2, 0, 0), dtype=np.int32)  # [surface, hole]

    def add(self, s: np.ndarray, z: np.ndarray, hole: np.ndarray) -> None:
        if not len(s):
            return
        ij = np.floor(np.stack([s, z]) / self.cell).astype(int)
        lo = np.minimum(ij.min(axis=1), self.origin) if self.counts.size else ij.min(axis=1)
        hi_old = self.origin + self.counts.shape[1:]
        hi = np.maximum(ij.max(axis=1) + 1, hi_old) if self.counts.size else ij.max(axis=1) + 1
        if self.counts.size == 0 or np.any(lo < self.origin) or np.any(hi > hi_old):
            grown = np.zeros((2, *(hi - lo)), dtype=np.int32)
            o = self.origin - lo
            grown[:, o[0] : o[0] + self.counts.shape[1], o[1] : o[1] + self.counts.shape[2]] = self.counts
            self.counts, self.origin = grown, lo
        ij -= self.origin[:, None]
        flat = np.ravel_multi_index((hole.astype(int), ij[0], ij[1]), self.counts.shape)
        self.counts += np.bincount(flat, minlength=self.counts.size).reshape(self.counts.shape).astype(np.int32)


def cast_votes(face: WallFace, rays_w: np.ndarray, centre: np.ndarray, depth: np.ndarray,
               z_bounds: tuple[float, float], config: dict) -> None:
    """Vote with one frame's sample rays (N, 3 world directions of z = 1 camera rays) and raw depths (N,)."""
    n, d = face.normal, face.mean[2]
    denom = rays_w @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (d - n @ centre) / denom
    ray_norm = np.linalg.norm(rays_w, axis=1)
    cos_inc = -denom / ray_norm
    ok = (denom < 0) & (t > config["min_depth_m"]) & (t < config["max_depth_m"])
    if not ok.any():
        return
    idx = np.flatnonzero(ok)
    x = centre + t[idx, None] * rays_w[idx]
    s = face.along(x)
    cell = config["opening_cell_m"]
    inside = ((s > face.s_range[0] + cell) & (s < face.s_range[1] - cell)
              & (x[:, 2] > z_bounds[0]) & (x[:, 2] < z_bounds[1]))
    idx, s, x = idx[inside], s[inside], x[inside]
    D, tt = depth[idx], t[idx]
    margin = config["opening_margin_m"]
    valid = np.isfinite(D) & (D > 0)
    surface = valid & (np.abs(D - tt) < margin)
    behind = valid & (D - tt > margin)
    glass = ~valid & (cos_inc[idx] > np.cos(np.radians(config["opening_max_incidence_deg"])))
    vote = surface | behind | glass
    face.votes.add(s[vote], x[vote, 2], (behind | glass)[vote])


def extract_openings(grid: VoteGrid, config: dict) -> list[OpeningBox]:
    """Rectangles of the cleaned hole cells of a face's grid."""
    if grid.counts.size == 0:
        return []
    surf, hole = grid.counts
    total = surf + hole
    holes = ((total >= config["opening_min_votes"]) & (hole >= config["opening_hole_ratio"] * total))
    mask = holes.astype(np.uint8)
    k = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    c = grid.cell
    out = []
    for i in range(1, n):
        # stats are (x, y, w, h) in the array's (column = z, row = s) layout
        z_i, s_i, z_n, s_n = stats[i, :4]
        s0, z0 = (grid.origin + [s_i, z_i]) * c
        s1, z1 = s0 + s_n * c, z0 + z_n * c
        if s1 - s0 >= config["opening_min_width_m"] and z1 - z0 >= config["opening_min_height_m"]:
            out.append(OpeningBox(float(s0), float(s1), float(z0), float(z1), int(hole[labels == i].sum())))
    return out


def classify(box: OpeningBox, floor: float, ceiling: float, config: dict) -> tuple[str, float, float]:
    """Kind (door when it reaches the floor, window otherwise) and the z range, a door extended to the floor."""
    z1 = min(box.z1, ceiling)
    if box.z0 - floor < config["door_floor_tol_m"]:
        return "door", floor, z1
    return "window", box.z0, z1
