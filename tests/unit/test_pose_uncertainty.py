"""Pose covariance propagation against finite differences (perturbing with perturb_pose) and Monte-Carlo."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.stats import chi2

from pipelines.core.pose_uncertainty import (
    amcl_to_pose_covariance,
    compose_covariance,
    compose_jacobians,
    inverse_covariance,
    inverse_jacobian,
    isotropic_pose_covariance,
    nees,
    point_jacobian_point,
    point_jacobian_pose,
    pose_errors_accumulate,
    propagate_point_covariance,
    random_walk_difference_covariance,
    sample_poses,
)
from pipelines.core.se3 import (
    invert_T,
    make_T,
    perturb_pose,
    perturb_poses,
    pose_difference,
    pose_differences,
    so3_exp,
)

N_MC = 20_000


def random_pose(rng: np.random.Generator) -> np.ndarray:
    return make_T(so3_exp(rng.normal(size=3)), rng.normal(scale=2.0, size=3))


def random_cov(rng: np.random.Generator, dim: int, scale: float) -> np.ndarray:
    A = rng.normal(size=(dim, dim))
    return scale**2 * (A @ A.T / dim + 0.2 * np.eye(dim))


def pose_fd_jacobian(f: Callable[[np.ndarray], np.ndarray], T: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of f with respect to ξ = [δt, δφ], perturbing T with se3.perturb_pose."""
    cols = [(f(perturb_pose(T, eps * e)) - f(perturb_pose(T, -eps * e))) / (2 * eps) for e in np.eye(6)]
    return np.stack(cols, axis=-1)


def assert_cov_close(emp: np.ndarray, ref: np.ndarray, rel: float) -> None:
    """Entries agree to rel · √(Σᵢᵢ Σⱼⱼ) (a correlation-scale tolerance that also works for singular Σ)."""
    s = np.sqrt(np.maximum(np.diag(ref), 0.0))
    np.testing.assert_array_less(np.abs(emp - ref), rel * np.outer(s, s) + 1e-14)


def test_isotropic_pose_covariance() -> None:
    np.testing.assert_allclose(isotropic_pose_covariance(0.1, 0.02), np.diag([0.01] * 3 + [4e-4] * 3))


def test_point_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(0)
    T, p = random_pose(rng), rng.normal(size=3)
    num = pose_fd_jacobian(lambda P: P[:3, :3] @ p + P[:3, 3], T)
    np.testing.assert_allclose(point_jacobian_pose(T, p), num, atol=1e-8)
    eps = 1e-6
    num_p = np.stack(
        [(T[:3, :3] @ (p + eps * e) - T[:3, :3] @ (p - eps * e)) / (2 * eps) for e in np.eye(3)], axis=1
    )
    np.testing.assert_allclose(point_jacobian_point(T), num_p, atol=1e-9)
    batch = rng.normal(size=(4, 5, 3))
    assert point_jacobian_pose(T, batch).shape == (4, 5, 3, 6)
    np.testing.assert_allclose(point_jacobian_pose(T, batch)[2, 3], point_jacobian_pose(T, batch[2, 3]))


def test_point_covariance_matches_monte_carlo() -> None:
    rng = np.random.default_rng(1)
    T = random_pose(rng)
    cov_pose = random_cov(rng, 6, 0.02)
    p = np.array([0.5, -0.2, 3.0])
    cov_p = np.diag([1e-4, 2e-4, 9e-4])
    poses = sample_poses(T, cov_pose, N_MC, rng)
    pc = p + rng.multivariate_normal(np.zeros(3), cov_p, N_MC)
    pw = np.einsum("nij,nj->ni", poses[:, :3, :3], pc) + poses[:, :3, 3]
    pred = propagate_point_covariance(T, p, cov_pose, cov_p)
    assert_cov_close(np.cov(pw.T), pred, 0.05)
    many = propagate_point_covariance(T, np.stack([p, 2 * p]), cov_pose, np.stack([cov_p, cov_p]))
    np.testing.assert_allclose(many[0], pred)
    np.testing.assert_allclose(
        propagate_point_covariance(T, p, cov_pose), pred - T[:3, :3] @ cov_p @ T[:3, :3].T
    )


def test_compose_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(2)
    T_a, T_b = random_pose(rng), random_pose(rng)
    ref = T_a @ T_b
    J_a, J_b = compose_jacobians(T_a, T_b)
    np.testing.assert_allclose(J_a, pose_fd_jacobian(lambda A: pose_difference(A @ T_b, ref), T_a), atol=1e-8)
    np.testing.assert_allclose(J_b, pose_fd_jacobian(lambda B: pose_difference(T_a @ B, ref), T_b), atol=1e-8)


@pytest.mark.parametrize("correlated", [False, True])
def test_compose_covariance_matches_monte_carlo(correlated: bool) -> None:
    rng = np.random.default_rng(3)
    T_a, T_b = random_pose(rng), random_pose(rng)
    joint = random_cov(rng, 12, 0.02)
    if not correlated:
        joint[:6, 6:] = joint[6:, :6] = 0.0
    xi = rng.multivariate_normal(np.zeros(12), joint, N_MC)
    composed = perturb_poses(T_a, xi[:, :6]) @ perturb_poses(T_b, xi[:, 6:])
    emp = np.cov(pose_differences(composed, T_a @ T_b).T)
    pred = compose_covariance(T_a, joint[:6, :6], T_b, joint[6:, 6:], joint[:6, 6:] if correlated else None)
    assert_cov_close(emp, pred, 0.05)


def test_inverse_jacobian_and_covariance() -> None:
    rng = np.random.default_rng(4)
    T = random_pose(rng)
    ref = invert_T(T)
    J = inverse_jacobian(T)
    np.testing.assert_allclose(J, pose_fd_jacobian(lambda P: pose_difference(invert_T(P), ref), T), atol=1e-8)
    np.testing.assert_allclose(inverse_jacobian(ref) @ J, np.eye(6), atol=1e-12)
    cov = random_cov(rng, 6, 0.02)
    np.testing.assert_allclose(inverse_covariance(ref, inverse_covariance(T, cov)), cov, atol=1e-15)
    poses = sample_poses(T, cov, N_MC, rng)
    inv = np.linalg.inv(poses)
    assert_cov_close(np.cov(pose_differences(inv, ref).T), inverse_covariance(T, cov), 0.05)


def test_amcl_mapping_matches_monte_carlo() -> None:
    rng = np.random.default_rng(5)
    # Camera 0.3 m ahead of and 0.1 m left of the base, 1.1 m up, looking forward (base x) and tilted down.
    R_base_cam = so3_exp([0.0, 0.2, 0.0]) @ np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    T_base_cam = make_T(R_base_cam, [0.3, 0.1, 1.1])
    x, y, yaw = 2.0, -1.0, 2.5
    cov3 = np.array([[0.04, 0.01, 0.002], [0.01, 0.02, -0.001], [0.002, -0.001, 0.003]])
    T, cov6 = amcl_to_pose_covariance(x, y, yaw, cov3, T_base_cam)
    np.testing.assert_allclose(T, make_T(so3_exp([0, 0, yaw]), [x, y, 0.0]) @ T_base_cam, atol=1e-12)
    s = rng.multivariate_normal([x, y, yaw], cov3, N_MC)
    bases = np.stack([make_T(so3_exp([0, 0, s_yaw]), [s_x, s_y, 0.0]) for s_x, s_y, s_yaw in s])
    emp = np.cov(pose_differences(bases @ T_base_cam, T).T)
    assert_cov_close(emp, cov6, 0.05)
    # The lever arm is what couples yaw into the camera position: δt = δyaw · e_z × l.
    lever = so3_exp([0, 0, yaw]) @ T_base_cam[:3, 3]
    np.testing.assert_allclose(cov6[0, 5], cov3[0, 2] - lever[1] * cov3[2, 2], atol=1e-15)
    np.testing.assert_allclose(cov6[1, 5], cov3[1, 2] + lever[0] * cov3[2, 2], atol=1e-15)
    assert np.linalg.matrix_rank(cov6) == 3
    _, full = amcl_to_pose_covariance(x, y, yaw, cov3, T_base_cam, sigma_z=0.01, sigma_tilt=0.005)
    assert np.linalg.matrix_rank(full) == 6


def test_sample_poses_reproduce_the_covariance_even_when_singular() -> None:
    rng = np.random.default_rng(6)
    T = random_pose(rng)
    cov = random_cov(rng, 6, 0.05)
    poses = sample_poses(T, cov, N_MC, rng)
    assert poses.shape == (N_MC, 4, 4)
    assert_cov_close(np.cov(pose_differences(poses, T).T), cov, 0.05)
    singular = np.diag([0.01, 0.01, 0.0, 0.0, 0.0, 0.001])
    d = pose_differences(sample_poses(T, singular, 1000, rng), T)
    assert np.abs(d[:, [2, 3, 4]]).max() < 1e-6


def test_nees_is_chi2_6_for_consistent_errors() -> None:
    rng = np.random.default_rng(7)
    T = random_pose(rng)
    cov = random_cov(rng, 6, 0.05)
    truths = sample_poses(T, cov, N_MC, rng)
    e = nees(T, truths, cov)
    assert e.shape == (N_MC,)
    assert e.mean() == pytest.approx(6.0, abs=4 * np.sqrt(12 / N_MC))
    assert np.mean(e < chi2.ppf(0.95, 6)) == pytest.approx(0.95, abs=0.01)
    # Symmetric in estimate and truth, and an overconfident (4× too small) covariance shows up.
    np.testing.assert_allclose(nees(truths[:10], T, cov), e[:10], rtol=1e-9)
    assert nees(T, truths, cov / 4).mean() == pytest.approx(24.0, rel=0.05)
    single = nees(T, truths[0], cov)
    assert single.shape == (1,) and single[0] == pytest.approx(e[0])


def test_random_walk_difference_matches_monte_carlo() -> None:
    """Two readings of one quantity through a random-walk error: e₂ = e₁ + w, fit errors independent."""
    rng = np.random.default_rng(3)
    P1, Q = np.diag([0.04, 0.01, 0.09]), np.diag([0.002, 0.001, 0.004])
    F1, F2 = np.diag([1e-4, 2e-4, 1e-4]), np.diag([3e-4, 1e-4, 2e-4])
    n = 200_000
    e1 = rng.multivariate_normal(np.zeros(3), P1, n)
    e2 = e1 + rng.multivariate_normal(np.zeros(3), Q, n)
    a = e1 + rng.multivariate_normal(np.zeros(3), F1, n)
    b = e2 + rng.multivariate_normal(np.zeros(3), F2, n)
    S = random_walk_difference_covariance(F1, P1, F2, P1 + Q)
    assert np.allclose(S, np.cov((a - b).T), atol=2e-4)
    assert np.allclose(S, random_walk_difference_covariance(F2, P1 + Q, F1, P1))  # order does not matter


def test_pose_errors_accumulate_only_where_the_covariance_grows() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(300.0)
    drifting = [
        isotropic_pose_covariance(0.01 + 0.01 * np.sqrt(s), np.radians(0.3) * (1 + np.sqrt(s))) for s in t
    ]
    amcl = [isotropic_pose_covariance(0.05 * f, np.radians(2.0) * f) for f in rng.uniform(0.5, 1.5, len(t))]
    assert pose_errors_accumulate(drifting)
    assert not pose_errors_accumulate(amcl)
    assert not pose_errors_accumulate([isotropic_pose_covariance(0.05, 0.03)] * 300)  # bounded, not growing
    assert not pose_errors_accumulate([None] * 10)  # no covariances at all
