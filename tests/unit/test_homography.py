"""Homographies against direct projection of 3D points, the textbook formula and closed forms."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.core.camera import PinholeCamera
from pipelines.core.homography import (
    apply_homography,
    apply_homography_to_boxes,
    plane_homography,
    plane_homography_from_poses,
    rotation_homography,
)
from pipelines.core.plane_space import orient_plane, tangent_basis, transform_plane
from pipelines.core.se3 import invert_T, make_T, so3_exp, transform_points

CAM_A = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
CAM_B = PinholeCamera(320, 240, 260.0, 262.0, 160.0, 118.0)
R_LOOK_Y = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # camera z → world +y, camera y → world −z


def two_cameras(yaw: float = 0.15, baseline: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    T_a = make_T(R_LOOK_Y, [0.0, 0.0, 1.2])
    T_b = make_T(so3_exp([0.05, -0.03, yaw]) @ R_LOOK_Y, [baseline, 0.1, 1.3])
    return T_a, T_b


def wall(T_a: np.ndarray) -> tuple[np.ndarray, float]:
    """A slanted wall 4 m in front of the cameras, normal oriented towards camera a (world frame)."""
    n = np.array([0.2, -1.0, 0.1]) / np.linalg.norm([0.2, -1.0, 0.1])
    n, d = orient_plane(n, float(n @ [0.0, 4.0, 1.0]), T_a[:3, 3])
    return n, float(d)


def points_on(n: np.ndarray, d: float, count: int, rng: np.random.Generator) -> np.ndarray:
    u, v = tangent_basis(n)
    return d * n + rng.uniform(-1, 1, (count, 1)) * u + rng.uniform(-1, 1, (count, 1)) * v


def project(cam: PinholeCamera, T_world_cam: np.ndarray, pts_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cam.project(transform_points(invert_T(T_world_cam), pts_w))


def test_plane_homography_maps_points_on_the_plane_exactly() -> None:
    rng = np.random.default_rng(0)
    T_a, T_b = two_cameras()
    n, d = wall(T_a)
    H = plane_homography_from_poses(CAM_A.K, CAM_B.K, T_a, T_b, n, d)
    pts = points_on(n, d, 200, rng)
    pix_a, z_a = project(CAM_A, T_a, pts)
    pix_b, z_b = project(CAM_B, T_b, pts)
    np.testing.assert_allclose(apply_homography(H, pix_a), pix_b, atol=1e-8)
    # Metric scale: the homogeneous coordinate is z_b / z_a.
    q = np.c_[pix_a, np.ones(len(pix_a))] @ H.T
    np.testing.assert_allclose(q[:, 2], z_b / z_a, rtol=1e-10)
    # Points off the plane (0.3 m in front of it) do not map onto their projections.
    off = pts + 0.3 * n
    err = np.linalg.norm(
        apply_homography(H, project(CAM_A, T_a, off)[0]) - project(CAM_B, T_b, off)[0], axis=1
    )
    assert err.min() > 0.5


def test_plane_homography_matches_the_textbook_form() -> None:
    T_a, T_b = two_cameras()
    n_w, d_w = wall(T_a)
    T_ba = invert_T(T_b) @ T_a
    n_a, d_a = transform_plane(invert_T(T_a), n_w, d_w)
    # Hartley & Zisserman write the plane nᵀX + d' = 0, i.e. d' = −d here: H = K_b (R − t nᵀ/d') K_a⁻¹.
    textbook = CAM_B.K @ (T_ba[:3, :3] - np.outer(T_ba[:3, 3], n_a) / -d_a) @ np.linalg.inv(CAM_A.K)
    np.testing.assert_allclose(
        plane_homography(CAM_A.K, CAM_B.K, T_ba, n_a, float(d_a)), textbook, atol=1e-12
    )
    np.testing.assert_allclose(
        plane_homography_from_poses(CAM_A.K, CAM_B.K, T_a, T_b, n_w, d_w), textbook, atol=1e-12
    )


@settings(max_examples=30)
@given(st.floats(-0.4, 0.4), st.floats(0.05, 1.0))
def test_homographies_both_ways_are_inverse(yaw: float, baseline: float) -> None:
    T_a, T_b = two_cameras(yaw, baseline)
    n, d = wall(T_a)
    H_ab = plane_homography_from_poses(CAM_A.K, CAM_B.K, T_a, T_b, n, d)
    H_ba = plane_homography_from_poses(CAM_B.K, CAM_A.K, T_b, T_a, n, d)
    np.testing.assert_allclose(H_ba @ H_ab, np.eye(3), atol=1e-9)


def test_rotation_homography_is_exact_for_a_pure_rotation_at_any_depth() -> None:
    rng = np.random.default_rng(1)
    T_a = make_T(R_LOOK_Y, [1.0, 2.0, 1.2])
    T_b = make_T(so3_exp([0.1, 0.05, -0.2]) @ R_LOOK_Y, [1.0, 2.0, 1.2])
    pts = transform_points(T_a, np.c_[rng.uniform(-1, 1, (50, 2)), rng.uniform(0.5, 20.0, 50)])
    pix_a, _ = project(CAM_A, T_a, pts)
    pix_b, _ = project(CAM_B, T_b, pts)
    H = rotation_homography(CAM_A.K, CAM_B.K, (invert_T(T_b) @ T_a)[:3, :3])
    np.testing.assert_allclose(apply_homography(H, pix_a), pix_b, atol=1e-8)
    # It is the plane homography in the limit of a plane at infinity.
    T_bt = make_T(so3_exp([0.1, 0.05, -0.2]), [0.3, 0.0, 0.1])
    H_far = plane_homography(CAM_A.K, CAM_B.K, T_bt, np.array([0.0, 0.0, -1.0]), -1e9)
    H_inf = rotation_homography(CAM_A.K, CAM_B.K, T_bt[:3, :3])
    np.testing.assert_allclose(H_far, H_inf, atol=1e-9)


def test_apply_homography_flags_points_behind_camera_b_and_keeps_shape() -> None:
    H = np.diag([2.0, 3.0, 1.0])
    H[2] = [0.0, 0.01, -1.0]  # w = 0.01·y − 1: positive only below y = 100
    pts = np.array([[[10.0, 200.0], [10.0, 50.0]]])
    out = apply_homography(H, pts)
    assert out.shape == (1, 2, 2)
    np.testing.assert_allclose(out[0, 0], [20.0, 600.0])
    assert np.isnan(out[0, 1]).all()


def test_boxes_map_to_the_bounding_box_of_their_corners() -> None:
    # Scale and shift: corners map exactly.
    H = np.array([[2.0, 0.0, 5.0], [0.0, 0.5, -3.0], [0.0, 0.0, 1.0]])
    boxes = np.array([[10.0, 20.0, 30.0, 60.0], [0.0, 0.0, 1.0, 1.0]])
    np.testing.assert_allclose(apply_homography_to_boxes(H, boxes), [[25, 7, 65, 27], [5, -3, 7, -2.5]])
    # A general plane homography: the result bounds every mapped point of the box (a box's image is a
    # convex quadrilateral, so its corners' bounding box bounds it) and touches the mapped corners.
    rng = np.random.default_rng(2)
    T_a, T_b = two_cameras()
    n, d = wall(T_a)
    H = plane_homography_from_poses(CAM_A.K, CAM_B.K, T_a, T_b, n, d)
    box = np.array([200.0, 150.0, 420.0, 330.0])
    out = apply_homography_to_boxes(H, box)[0]
    inside = apply_homography(H, rng.uniform(box[:2], box[2:], (500, 2)))
    assert (inside >= out[:2] - 1e-9).all() and (inside <= out[2:] + 1e-9).all()
    corners = apply_homography(H, np.array([[200.0, 150.0], [420, 150], [420, 330], [200, 330]]))
    np.testing.assert_allclose(out, np.r_[corners.min(0), corners.max(0)])
    clipped = apply_homography_to_boxes(
        H, np.array([[-500.0, -500.0, 100.0, 100.0]]), (CAM_B.width, CAM_B.height)
    )
    assert (clipped[0, :2] >= 0).all() and clipped[0, 2] <= CAM_B.width and clipped[0, 3] <= CAM_B.height
    # A box with a corner behind camera b is invalid.
    H_behind = np.array([[1.0, 0, 0], [0, 1, 0], [0.0, 0.01, -1.0]])
    assert np.isnan(apply_homography_to_boxes(H_behind, np.array([[0.0, 50.0, 10.0, 200.0]]))).all()
