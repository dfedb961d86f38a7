"""Registering a depth image into another camera (e.g. Kinect v1 depth into its colour camera).

Each valid depth pixel is back-projected with the depth intrinsics, moved into the target camera by
the rigid extrinsic, and re-projected with the target intrinsics onto the nearest pixel centre. Where
several points land on one pixel the nearest surface wins (z-buffer); pixels nothing lands on are 0.
Computed in float32 (sub-millimetre at indoor ranges), which makes a 640×480 frame take a few ms.
"""

from __future__ import annotations

import numpy as np


def register_depth(
    depth: np.ndarray,
    K_depth: np.ndarray,
    K_target: np.ndarray,
    T_target_depth: np.ndarray,
    size: tuple[int, int],
) -> np.ndarray:
    """Depth (metres, 0/NaN invalid) of the depth camera seen from the target camera.

    K_depth, K_target: 3×3 pinhole intrinsics; T_target_depth: 4×4 rigid transform with
    p_target = R p_depth + t; size: (width, height) of the output. Returns float32 z-depths in the
    target camera, 0 where no point lands.
    """
    width, height = size
    h, w = depth.shape
    R = np.asarray(T_target_depth[:3, :3], dtype=np.float32)
    t = np.asarray(T_target_depth[:3, 3], dtype=np.float32)
    # Normalized ray coordinates of every column and row of the depth image.
    a = ((np.arange(w) - K_depth[0, 2]) / K_depth[0, 0]).astype(np.float32)
    b = ((np.arange(h) - K_depth[1, 2]) / K_depth[1, 1]).astype(np.float32)
    vv, uu = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[vv, uu].astype(np.float32)
    a, b = a[uu], b[vv]
    x, y, z = ((R[k, 0] * a + R[k, 1] * b + R[k, 2]) * z + t[k] for k in range(3))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(np.float32(K_target[0, 0]) * x / z + np.float32(K_target[0, 2]))
        v = np.rint(np.float32(K_target[1, 1]) * y / z + np.float32(K_target[1, 2]))
    ok = (z > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    flat = v[ok].astype(np.intp) * width + u[ok].astype(np.intp)
    zbuf = np.full(width * height, np.inf, dtype=np.float32)
    np.minimum.at(zbuf, flat, z[ok])
    zbuf[np.isinf(zbuf)] = 0.0
    return zbuf.reshape(height, width)
