"""Gravity-aligned oriented 3D boxes: corners, point containment, footprints and 3D IoU.

A box is (centre (3,), size (3,), yaw): full extents along its own x, y (rotated by `yaw` about world z)
and world z, the convention of gt/objects.parquet and of the object maps. Corners are numbered bottom
face first, counter-clockwise seen from above starting at (−x, −y), then the top face in the same order:

    corner k: sign_x = (−, +, +, −)[k % 4], sign_y = (−, −, +, +)[k % 4], sign_z = − for k < 4, + else

Used by the object mapping (association, duplicate merging) and by `semmap eval objects`, so both mean
the same box and the same IoU.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon

_SIGNS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]],
    dtype=float,
)


def yaw_rotation(yaw: float | np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about world z by `yaw` (...): a box's axes in world coordinates, as columns."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def box_corners(centre: np.ndarray, size: np.ndarray, yaw: float) -> np.ndarray:
    """(8, 3) world corners in the order of the module docstring."""
    local = 0.5 * _SIGNS * np.asarray(size, float)
    return np.asarray(centre, float) + local @ yaw_rotation(yaw).T


def points_in_box(points: np.ndarray, centre: np.ndarray, size: np.ndarray, yaw: float) -> np.ndarray:
    """(N,) bool: which world points lie inside the box (boundary included)."""
    local = (np.asarray(points, float) - np.asarray(centre, float)) @ yaw_rotation(yaw)
    return np.all(np.abs(local) <= 0.5 * np.asarray(size, float) + 1e-9, axis=1)


def footprint(centre: np.ndarray, size: np.ndarray, yaw: float) -> Polygon:
    """The box's footprint on the floor plane (a shapely rectangle in world x, y)."""
    return Polygon(box_corners(centre, size, yaw)[:4, :2])


def box_volume(size: np.ndarray) -> float:
    return float(np.prod(np.asarray(size, float)))


def intersection_volume(a: tuple, b: tuple) -> float:
    """Volume shared by two boxes, each (centre, size, yaw): footprint overlap × z overlap (exact for
    gravity-aligned boxes)."""
    (ca, sa, ya), (cb, sb, yb) = a, b
    dz = min(ca[2] + sa[2] / 2, cb[2] + sb[2] / 2) - max(ca[2] - sa[2] / 2, cb[2] - sb[2] / 2)
    if dz <= 0:
        return 0.0
    area = footprint(ca, sa, ya).intersection(footprint(cb, sb, yb)).area
    return float(area * dz)


def iou_3d(a: tuple, b: tuple) -> float:
    """3D intersection over union of two boxes, each (centre, size, yaw)."""
    inter = intersection_volume(a, b)
    union = box_volume(a[1]) + box_volume(b[1]) - inter
    return inter / union if union > 0 else 0.0


def iou_matrix(pred: list[tuple], gt: list[tuple]) -> np.ndarray:
    """(P, G) 3D IoU of every pair; pairs whose bounding circles do not meet are skipped (IoU 0)."""
    out = np.zeros((len(pred), len(gt)))
    if not pred or not gt:
        return out
    pc = np.array([p[0][:2] for p in pred])
    gc = np.array([g[0][:2] for g in gt])
    pr = np.array([0.5 * np.hypot(p[1][0], p[1][1]) for p in pred])
    gr = np.array([0.5 * np.hypot(g[1][0], g[1][1]) for g in gt])
    near = np.linalg.norm(pc[:, None] - gc[None], axis=2) < pr[:, None] + gr[None]
    for i, j in zip(*np.nonzero(near), strict=True):
        out[i, j] = iou_3d(pred[i], gt[j])
    return out


def ray_box_intervals(
    centres: np.ndarray, sizes: np.ndarray, yaws: np.ndarray, eye: np.ndarray, rays: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where rays (R, 3) from `eye` enter and leave each of K boxes: (K, R) parameters t_enter, t_exit
    in units of the rays' length (t_exit < max(t_enter, 0) where a ray misses), by the slab method in
    each box's frame. Rays with camera z = 1 give z-depths, comparable with a depth image."""
    half = 0.5 * np.asarray(sizes, float)
    R = yaw_rotation(np.broadcast_to(yaws, len(half)))
    origin = np.einsum("kji,kj->ki", R, eye - np.asarray(centres, float))  # the eye in each box's frame
    dirs = np.einsum("kji,rj->kri", R, rays)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half[:, None] - origin[:, None]) / dirs
        t2 = (half[:, None] - origin[:, None]) / dirs
    return np.nanmax(np.minimum(t1, t2), axis=-1), np.nanmin(np.maximum(t1, t2), axis=-1)
