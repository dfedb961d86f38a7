"""Normals of an organized point grid (a back-projected depth image), by smoothed central differences.

Faster than a KD-tree normal estimate and exact for planes: the grid's neighbours are the image's, so
a frame's normals cost a few vectorized array operations. Smoothing (a box filter over valid points)
averages the depth noise before differencing; pixels next to a depth discontinuity get no normal.
"""

from __future__ import annotations

import cv2
import numpy as np


def organized_normals(
    points: np.ndarray, *, smooth: int = 3, step: int = 1, max_jump: float = 0.08
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (H, W, 3) oriented towards the origin (the camera) and their validity mask (H, W).

    points: (H, W, 3) camera-frame points, NaN where invalid. smooth: box-filter size (odd, 1 = none).
    step: half-baseline of the differences in grid cells. max_jump: a neighbour whose depth differs by
    more than max_jump · z · step (a depth edge) invalidates the normal.
    """
    valid = np.isfinite(points[..., 2])
    P = np.where(valid[..., None], points, 0.0).astype(np.float32)
    if smooth > 1:
        w = cv2.blur(valid.astype(np.float32), (smooth, smooth))
        P = cv2.blur(P, (smooth, smooth)) / np.maximum(w, 1e-6)[..., None]
    H, W = valid.shape
    n = np.zeros((H, W, 3), np.float32)
    ok = np.zeros((H, W), bool)
    s = step
    if 2 * s >= H or 2 * s >= W:
        return n, ok
    c = (slice(s, H - s), slice(s, W - s))
    left, right = P[s:-s, : -2 * s], P[s:-s, 2 * s :]
    up, down = P[: -2 * s, s:-s], P[2 * s :, s:-s]
    cross = np.cross(right - left, down - up)
    norm = np.linalg.norm(cross, axis=-1)
    z = points[c][..., 2]
    v = valid
    good = v[c] & v[s:-s, : -2 * s] & v[s:-s, 2 * s :] & v[: -2 * s, s:-s] & v[2 * s :, s:-s]
    zs = np.nan_to_num(points[..., 2])
    jump = np.maximum.reduce([
        np.abs(zs[s:-s, : -2 * s] - z), np.abs(zs[s:-s, 2 * s :] - z),
        np.abs(zs[: -2 * s, s:-s] - z), np.abs(zs[2 * s :, s:-s] - z),
    ])  # fmt: skip
    good &= (jump < max_jump * np.nan_to_num(z) * s) & (norm > 0)
    unit = cross / np.maximum(norm, 1e-12)[..., None]
    flip = np.einsum("...i,...i->...", unit, np.nan_to_num(points[c])) > 0
    unit[flip] *= -1.0
    n[c] = unit
    ok[c] = good
    return n, ok
