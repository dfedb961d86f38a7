"""Homographies between two pinhole cameras: induced by a plane, or by a pure rotation (plane at infinity).

Frames: camera a and camera b (OpenCV), T_b_a maps a-frame points to b: X_b = R_ba X_a + t_ba. A plane
n_aᵀX = d_a in frame a (the plane_space convention, n·x = d) gives, for its points, n_aᵀX_a / d_a = 1, so
X_b = (R_ba + t_ba n_aᵀ / d_a) X_a and the pixels map by H = K_b (R_ba + t_ba n_aᵀ / d_a) K_a⁻¹. (This is
the textbook K_b (R − t nᵀ/d) K_a⁻¹ for planes written nᵀX + d = 0.) H is returned in its metric scale,
for which the third homogeneous coordinate of H x̃_a is z_b / z_a: positive iff the plane point lies in
front of camera b.
"""

from __future__ import annotations

import numpy as np

from pipelines.core.plane_space import transform_plane
from pipelines.core.se3 import invert_T


def plane_homography(
    K_a: np.ndarray, K_b: np.ndarray, T_b_a: np.ndarray, n_a: np.ndarray, d_a: float
) -> np.ndarray:
    """3×3 homography a → b induced by the a-frame plane n_a·X = d_a (d_a ≠ 0: not through camera a)."""
    R, t = T_b_a[:3, :3], T_b_a[:3, 3]
    return K_b @ (R + np.outer(t, n_a) / d_a) @ np.linalg.inv(K_a)


def plane_homography_from_poses(
    K_a: np.ndarray,
    K_b: np.ndarray,
    T_world_a: np.ndarray,
    T_world_b: np.ndarray,
    n_w: np.ndarray,
    d_w: float,
) -> np.ndarray:
    """Homography a → b induced by the world plane n_w·X = d_w, from the cameras' T_world_cam poses."""
    n_a, d_a = transform_plane(invert_T(T_world_a), n_w, d_w)
    return plane_homography(K_a, K_b, invert_T(T_world_b) @ T_world_a, n_a, float(d_a))


def rotation_homography(K_a: np.ndarray, K_b: np.ndarray, R_b_a: np.ndarray) -> np.ndarray:
    """Infinite homography K_b R_ba K_a⁻¹: exact for a pure rotation or for points at infinity."""
    return K_b @ R_b_a @ np.linalg.inv(K_a)


def apply_homography(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map pixels (..., 2) by H; NaN where the homogeneous scale is ≤ 0 (behind camera b)."""
    p = np.asarray(points, dtype=float)
    q = p @ H[:, :2].T + H[:, 2]
    w = q[..., 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(w > 0, q[..., :2] / w, np.nan)


def apply_homography_to_boxes(
    H: np.ndarray, boxes: np.ndarray, image_size: tuple[int, int] | None = None
) -> np.ndarray:
    """Axis-aligned boxes (N, 4) [x1, y1, x2, y2] → bounding boxes of their 4 mapped corners.

    A box with a corner behind camera b is NaN. image_size = (width, height) clips to [0, w] × [0, h].
    """
    b = np.asarray(boxes, dtype=float).reshape(-1, 4)
    corners = np.stack([b[:, [0, 1]], b[:, [2, 1]], b[:, [2, 3]], b[:, [0, 3]]], axis=1)
    mapped = apply_homography(H, corners)
    out = np.concatenate([mapped.min(axis=1), mapped.max(axis=1)], axis=1)
    if image_size is not None:
        w, h = image_size
        out = np.clip(out, 0.0, [w, h, w, h])
    return out
