"""Depth registration against closed forms: fronto-parallel planes, single points, occlusion."""

from __future__ import annotations

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.depth_registration import register_depth
from pipelines.core.se3 import make_T, so3_exp, transform_points

DEPTH_CAM = PinholeCamera(80, 60, 70.0, 72.0, 39.5, 29.5)
TARGET_CAM = PinholeCamera(100, 70, 60.0, 61.0, 50.0, 35.0)


def _single_pixel(u: int, v: int, z: float, cam: PinholeCamera = DEPTH_CAM) -> np.ndarray:
    d = np.zeros((cam.height, cam.width), np.float32)
    d[v, u] = z
    return d


def test_fronto_parallel_plane_moves_by_the_closed_form() -> None:
    Z, t = 2.0, np.array([0.1, -0.05, 0.2])
    depth = np.full((DEPTH_CAM.height, DEPTH_CAM.width), Z, np.float32)
    out = register_depth(depth, DEPTH_CAM.K, TARGET_CAM.K, make_T(np.eye(3), t), (100, 70))
    assert out.shape == (70, 100) and out.dtype == np.float32
    covered = out > 0
    # With R = I the plane stays fronto-parallel, at Z + t_z.
    np.testing.assert_allclose(out[covered], Z + t[2], rtol=1e-6)

    # It covers the rectangle the depth image's corner pixels map to:
    # u_c = f_c ((u - c) / f Z + t_x) / (Z + t_z) + c_c.
    def to_target(u: float, v: float) -> tuple[float, float]:
        x = (u - DEPTH_CAM.cx) / DEPTH_CAM.fx * Z + t[0]
        y = (v - DEPTH_CAM.cy) / DEPTH_CAM.fy * Z + t[1]
        return TARGET_CAM.fx * x / (Z + t[2]) + TARGET_CAM.cx, TARGET_CAM.fy * y / (Z + t[2]) + TARGET_CAM.cy

    (u0, v0), (u1, v1) = to_target(0, 0), to_target(DEPTH_CAM.width - 1, DEPTH_CAM.height - 1)
    vv, uu = np.nonzero(covered)
    assert (uu.min(), uu.max(), vv.min(), vv.max()) == (round(u0), round(u1), round(v0), round(v1))
    # The target samples the plane more finely than the depth image: holes only where no point lands.
    assert covered[vv.min() : vv.max() + 1, uu.min() : uu.max() + 1].mean() > 0.6


def test_single_point_lands_where_the_camera_model_projects_it() -> None:
    T = make_T(so3_exp([0.02, -0.05, 0.03]), [-0.024, -0.006, 0.01])
    u, v, z = 17, 41, 1.37
    out = register_depth(_single_pixel(u, v, z), DEPTH_CAM.K, TARGET_CAM.K, T, (100, 70))
    p = transform_points(T, DEPTH_CAM.backproject(np.array([[u, v]], float), np.array([z])))
    pix, depth = TARGET_CAM.project(p)
    vv, uu = np.nonzero(out)
    assert (uu.tolist(), vv.tolist()) == ([round(pix[0, 0])], [round(pix[0, 1])])
    np.testing.assert_allclose(out[vv[0], uu[0]], depth[0], rtol=1e-6)


def test_z_buffer_keeps_the_nearer_of_two_surfaces() -> None:
    # Equal focal lengths and a baseline t_x: a pixel shifts by f t_x / Z, so a point at 1 m and one
    # at 2 m, 5 px apart, land on the same pixel. Both memory orders (near first, far first).
    cam = PinholeCamera(100, 20, 100.0, 100.0, 49.5, 9.5)
    for tx, near_u, far_u, lands in ((0.1, 50, 55, 60), (-0.1, 60, 55, 50)):
        d = np.zeros((20, 100), np.float32)
        d[10, near_u], d[10, far_u] = 1.0, 2.0
        out = register_depth(d, cam.K, cam.K, make_T(np.eye(3), [tx, 0.0, 0.0]), (100, 20))
        assert np.flatnonzero(out).tolist() == [10 * 100 + lands]
        assert out[10, lands] == np.float32(1.0)


def test_near_patch_occludes_the_background_plane() -> None:
    depth = np.full((DEPTH_CAM.height, DEPTH_CAM.width), 3.0, np.float32)
    depth[20:30, 30:40] = 1.0
    out = register_depth(depth, DEPTH_CAM.K, TARGET_CAM.K, make_T(np.eye(3), [0.05, 0.0, 0.0]), (100, 70))
    # The patch's centre pixel in the target shows the near surface, not the plane behind it.
    x = (34.5 - DEPTH_CAM.cx) / DEPTH_CAM.fx * 1.0 + 0.05
    y = (24.5 - DEPTH_CAM.cy) / DEPTH_CAM.fy * 1.0
    uc, vc = TARGET_CAM.fx * x + TARGET_CAM.cx, TARGET_CAM.fy * y + TARGET_CAM.cy
    patch = out[round(vc) - 2 : round(vc) + 3, round(uc) - 2 : round(uc) + 3]
    np.testing.assert_allclose(patch, 1.0)
    assert set(np.unique(out)) <= {0.0, 1.0, 3.0}


def test_invalid_pixels_and_points_behind_the_target_are_dropped() -> None:
    depth = np.full((DEPTH_CAM.height, DEPTH_CAM.width), np.nan, np.float32)
    depth[:, ::2] = 0.0
    out = register_depth(depth, DEPTH_CAM.K, TARGET_CAM.K, np.eye(4), (100, 70))
    assert not out.any()
    plane = np.full((DEPTH_CAM.height, DEPTH_CAM.width), 2.0, np.float32)
    behind = register_depth(plane, DEPTH_CAM.K, TARGET_CAM.K, make_T(np.eye(3), [0, 0, -2.5]), (100, 70))
    assert not behind.any()
