"""se3.py and camera.py against independent computations: round trips, finite differences, closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import (
    hat,
    invert_T,
    is_rigid,
    make_T,
    perturb_pose,
    perturb_poses,
    pose_difference,
    pose_differences,
    project_to_so3,
    rotation_between,
    rotation_deviation,
    so3_exp,
    so3_log,
    transform_points,
)

vec3 = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))
rotvec = arrays(np.float64, 3, elements=st.floats(-1.7, 1.7))  # norm < π: Log is unique
CAM = PinholeCamera(640, 480, 525.0, 520.0, 319.5, 239.5)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    return make_T(so3_exp(rng.normal(size=3)), rng.normal(size=3))


@given(rotvec)
def test_so3_exp_log_round_trip(phi: np.ndarray) -> None:
    R = so3_exp(phi)
    assert rotation_deviation(R) < 1e-12 and np.linalg.det(R) > 0
    np.testing.assert_allclose(so3_log(R), phi, atol=1e-9)


def test_so3_exp_matches_rodrigues_and_hat_is_cross() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(hat(a) @ b, np.cross(a, b), atol=1e-14)
    np.testing.assert_allclose(hat(np.stack([a, b]))[1], hat(b))
    angle = np.linalg.norm(a)
    K = hat(a / angle)
    rodrigues = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    np.testing.assert_allclose(so3_exp(a), rodrigues, atol=1e-12)


@settings(max_examples=50)
@given(vec3, rotvec, vec3, rotvec)
def test_perturb_and_difference_are_inverse(t: np.ndarray, phi: np.ndarray, dt: np.ndarray, dphi: np.ndarray):
    T = make_T(so3_exp(phi), t)
    delta = np.concatenate([dt, dphi])
    np.testing.assert_allclose(pose_difference(perturb_pose(T, delta), T), delta, atol=1e-9)
    np.testing.assert_allclose(perturb_pose(T, pose_difference(T, T)), T, atol=1e-12)


def test_batched_perturb_and_difference_match_single() -> None:
    rng = np.random.default_rng(1)
    T = random_pose(rng)
    deltas = rng.normal(scale=0.3, size=(7, 6))
    poses = perturb_poses(T, deltas)
    for P, delta in zip(poses, deltas, strict=True):
        np.testing.assert_allclose(P, perturb_pose(T, delta), atol=1e-14)
    np.testing.assert_allclose(pose_differences(poses, T), deltas, atol=1e-12)
    np.testing.assert_allclose(pose_differences(T, poses)[3], pose_difference(T, poses[3]), atol=1e-14)


def test_rigid_algebra() -> None:
    rng = np.random.default_rng(2)
    T = random_pose(rng)
    np.testing.assert_allclose(T @ invert_T(T), np.eye(4), atol=1e-12)
    p = rng.normal(size=(5, 3))
    homog = np.c_[p, np.ones(5)] @ T.T
    np.testing.assert_allclose(transform_points(T, p), homog[:, :3], atol=1e-12)
    assert is_rigid(T)
    bad = T.copy()
    bad[:3, :3] *= 1.01
    assert not is_rigid(bad)
    reflect = T.copy()
    reflect[:3, 0] *= -1
    assert not is_rigid(reflect)


def test_project_to_so3_on_perturbed_rotation() -> None:
    rng = np.random.default_rng(3)
    R = so3_exp(rng.normal(size=3))
    M = R + rng.normal(scale=1e-3, size=(3, 3))
    P = project_to_so3(M)
    assert rotation_deviation(P) < 1e-12 and np.linalg.det(P) > 0
    assert rotation_deviation(M) > 1e-4
    # The projection is the closest rotation: closer to M than R and than rotations near P.
    dist = np.linalg.norm(P - M)
    assert dist <= np.linalg.norm(R - M)
    for _ in range(20):
        assert dist <= np.linalg.norm(so3_exp(rng.normal(scale=1e-3, size=3)) @ P - M) + 1e-15
    np.testing.assert_allclose(project_to_so3(R), R, atol=1e-12)


@pytest.mark.parametrize(
    ("a", "b"),
    [
        ([1.0, 2.0, 3.0], [-2.0, 0.5, 1.0]),
        ([0.0, 0.0, 1.0], [0.0, 0.0, 5.0]),  # parallel
        ([0.0, 1.0, 1.0], [0.0, -1.0, -1.0]),  # opposite
        ([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),  # opposite along x (fallback axis)
    ],
)
def test_rotation_between(a: list[float], b: list[float]) -> None:
    a_, b_ = np.asarray(a), np.asarray(b)
    R = rotation_between(a_, b_)
    assert rotation_deviation(R) < 1e-12 and np.linalg.det(R) > 0
    np.testing.assert_allclose(R @ a_ / np.linalg.norm(a_), b_ / np.linalg.norm(b_), atol=1e-12)
    # Smallest rotation: its angle is the angle between the directions.
    angle = np.arctan2(np.linalg.norm(np.cross(a_, b_)), a_ @ b_)
    assert np.linalg.norm(so3_log(R)) == pytest.approx(angle, abs=1e-9)


def test_projection_backprojection_round_trip() -> None:
    rng = np.random.default_rng(4)
    pts = np.c_[rng.uniform(-2, 2, (100, 2)), rng.uniform(0.3, 8.0, 100)]
    pix, z = CAM.project(pts)
    np.testing.assert_allclose(z, pts[:, 2])
    np.testing.assert_allclose(CAM.backproject(pix, z), pts, atol=1e-12)
    np.testing.assert_allclose(np.c_[pix, np.ones(100)] * z[:, None], pts @ CAM.K.T, atol=1e-9)


def test_project_jacobian_matches_finite_differences() -> None:
    p = np.array([0.4, -0.3, 2.5])
    eps = 1e-6
    num = np.stack(
        [
            (CAM.project((p + eps * e)[None])[0][0] - CAM.project((p - eps * e)[None])[0][0]) / (2 * eps)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(CAM.project_jacobian(p), num, rtol=1e-7, atol=1e-6)


def test_depth_to_points_and_rays_agree() -> None:
    cam = CAM.scaled(64, 48)
    depth = np.full((48, 64), 2.0, np.float32)
    depth[0, 0] = 0.0
    depth[1, 1] = np.nan
    pts, vu = cam.depth_to_points(depth)
    assert len(pts) == 64 * 48 - 2
    np.testing.assert_allclose(pts, cam.rays()[vu[:, 0], vu[:, 1]] * 2.0, atol=1e-12)
    pix, _ = cam.project(pts)
    np.testing.assert_allclose(pix, vu[:, ::-1], atol=1e-9)


def test_scaled_camera_keeps_pixel_centres() -> None:
    half = CAM.scaled(320, 240)
    # The centre of full-resolution pixel block (0..1) maps to half-resolution pixel 0.
    p = CAM.backproject(np.array([[0.5, 0.5]]), np.array([1.0]))
    np.testing.assert_allclose(half.project(p)[0], [[0.0, 0.0]], atol=1e-12)
