"""Plane Parameter Space: conversions, transforms, propagation, fitting and circular azimuth, checked
against finite differences, round trips and Monte-Carlo."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.core.angles import wrap_angle
from pipelines.core.plane_space import (
    azimuth_difference,
    circular_mean,
    fit_plane,
    fit_vertical_plane,
    flip_pps,
    fuse_pps,
    orient_plane,
    plane_jacobian,
    plane_to_pps,
    pps_bhattacharyya,
    pps_difference,
    pps_jacobian,
    pps_mahalanobis_sq,
    pps_to_plane,
    tangent_basis,
    transform_plane,
    transform_plane_jacobians,
    world_pps_from_camera_plane,
    world_pps_from_camera_pps,
)
from pipelines.core.pose_uncertainty import sample_poses
from pipelines.core.se3 import invert_T, make_T, perturb_pose, so3_exp

N_MC = 20_000
DEG = np.pi / 180


def fd_jacobian(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    return np.stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(len(x))], axis=-1)


def assert_cov_close(emp: np.ndarray, ref: np.ndarray, rel: float) -> None:
    """Entries agree to rel · √(Σᵢᵢ Σⱼⱼ) (a correlation-scale tolerance that also works for singular Σ)."""
    s = np.sqrt(np.maximum(np.diag(ref), 0.0))
    np.testing.assert_array_less(np.abs(emp - ref), rel * np.outer(s, s) + 1e-14)


def assert_whitened_close(emp: np.ndarray, ref: np.ndarray, tol: float) -> None:
    """L⁻¹ emp L⁻ᵀ ≈ I for ref = L Lᵀ (regular ref): a scale-free comparison of covariance matrices."""
    L = np.linalg.cholesky(ref)
    W = np.linalg.solve(L, np.linalg.solve(L, emp).T)
    np.testing.assert_array_less(np.abs(W - np.eye(len(ref))), tol)


def circular_cov(samples: np.ndarray, mean: np.ndarray, azimuth_index: int = 1) -> np.ndarray:
    """Covariance of PPS samples about mean, the azimuth differenced circularly."""
    delta = pps_difference(samples, mean, azimuth_index)
    return delta.T @ delta / len(delta)


def sample_planes(n: np.ndarray, d: float, cov_nd: np.ndarray, count: int, rng: np.random.Generator):
    """Planes drawn from a rank-3 (n, d) covariance: n moves in its tangent plane, then renormalized."""
    delta = rng.multivariate_normal(np.zeros(4), cov_nd, count, method="eigh")
    normals = n + delta[:, :3]
    return normals / np.linalg.norm(normals, axis=1, keepdims=True), d + delta[:, 3]


def tangent_cov(n: np.ndarray, sigma_n: float, sigma_d: float, rho: float = 0.3) -> np.ndarray:
    u, v = tangent_basis(n)
    G = np.zeros((4, 3))
    G[:3, 0], G[:3, 1], G[3, 2] = u, v, 1.0
    C = np.diag([sigma_n**2, (0.7 * sigma_n) ** 2, sigma_d**2])
    C[0, 2] = C[2, 0] = rho * sigma_n * sigma_d
    return G @ C @ G.T


# --- circular azimuth -----------------------------------------------------------------------------------


def test_azimuth_difference_and_circular_mean_across_180() -> None:
    assert float(azimuth_difference(179 * DEG, -179 * DEG)) == pytest.approx(-2 * DEG)
    assert float(azimuth_difference(-179 * DEG, 179 * DEG)) == pytest.approx(2 * DEG)
    assert abs(float(circular_mean(np.array([179, -179, 180]) * DEG))) == pytest.approx(np.pi)
    m = float(circular_mean(np.array([178, -176]) * DEG, np.array([1.0, 1.0])))
    assert m == pytest.approx(-179 * DEG)
    np.testing.assert_allclose(circular_mean(np.array([[10, 30], [170, -170]]) * DEG), [20 * DEG, np.pi])


def test_mahalanobis_and_bhattacharyya_difference_azimuth_circularly() -> None:
    cov = np.diag([(1 * DEG) ** 2, (2 * DEG) ** 2, 0.02**2])
    a, b = np.array([np.pi / 2, 179 * DEG, 2.0]), np.array([np.pi / 2, -179 * DEG, 2.01])
    m = float(pps_mahalanobis_sq(a, cov, b, cov))
    delta = np.array([0.0, -2 * DEG, -0.01])
    assert m == pytest.approx(delta @ np.linalg.solve(2 * cov, delta))
    assert m < 2.0  # 2° apart, not 358°
    assert float(pps_bhattacharyya(a, cov, b, cov)) == pytest.approx(delta @ np.linalg.solve(cov, delta) / 8)
    assert float(pps_bhattacharyya(a, cov, a, cov)) == pytest.approx(0.0, abs=1e-12)
    assert float(pps_bhattacharyya(a, cov, a, 4 * cov)) > 0.0
    batch = pps_mahalanobis_sq(np.stack([a, a]), np.stack([cov, cov]), np.stack([b, a]), cov)
    np.testing.assert_allclose(batch, [m, 0.0], atol=1e-12)
    # (φ, d) vectors of vertical walls: azimuth first.
    two = pps_mahalanobis_sq(a[1:], cov[1:, 1:], b[1:], cov[1:, 1:], azimuth_index=0)
    assert float(two) == pytest.approx(m)


def test_fuse_pps_is_wrap_safe_and_matches_information_form() -> None:
    cov = np.diag([(1 * DEG) ** 2, (2 * DEG) ** 2, 0.02**2])
    means = np.array([[np.pi / 2, 179 * DEG, 2.0], [np.pi / 2, -179 * DEG, 2.02]])
    mean, fused = fuse_pps(means, np.stack([cov, cov]))
    assert abs(mean[1]) == pytest.approx(np.pi)
    np.testing.assert_allclose(mean[[0, 2]], [np.pi / 2, 2.01])
    np.testing.assert_allclose(fused, cov / 2)
    # Away from the wrap it is the plain product of Gaussians.
    rng = np.random.default_rng(0)
    ms = np.array([[1.5, 0.3, 1.0], [1.6, 0.35, 1.1], [1.55, 0.2, 0.9]])
    covs = np.stack([np.diag(rng.uniform(0.5, 2.0, 3)) * 1e-3 for _ in range(3)])
    info = np.linalg.inv(covs)
    expect = np.linalg.solve(info.sum(0), np.einsum("kij,kj->i", info, ms))
    mean, fused = fuse_pps(ms, covs)
    np.testing.assert_allclose(mean, expect)
    np.testing.assert_allclose(fused, np.linalg.inv(info.sum(0)))
    # Shifting every azimuth by a constant (across ±π) shifts the fused one by the same amount.
    shifted = ms.copy()
    shifted[:, 1] = wrap_angle(shifted[:, 1] + 2.9)
    np.testing.assert_allclose(fuse_pps(shifted, covs)[0][1], wrap_angle(expect[1] + 2.9), atol=1e-12)


# --- PPS conversions -------------------------------------------------------------------------------------


@settings(max_examples=60)
@given(st.floats(0.05, np.pi - 0.05), st.floats(-np.pi + 1e-6, np.pi), st.floats(-5.0, 5.0))
def test_pps_round_trips(theta: float, phi: float, d: float) -> None:
    pps = np.array([theta, phi, d])
    n, d_out = pps_to_plane(pps)
    assert np.linalg.norm(n) == pytest.approx(1.0)
    np.testing.assert_allclose(plane_to_pps(n, d_out), pps, atol=1e-9)
    np.testing.assert_allclose(np.arccos(n[2]), theta, atol=1e-7)
    np.testing.assert_allclose(pps_to_plane(plane_to_pps(n, d))[0], n, atol=1e-12)


def test_pps_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        x = np.r_[n, rng.normal()]
        num = fd_jacobian(lambda v: plane_to_pps(v[:3] / np.linalg.norm(v[:3]), v[3]), x)
        np.testing.assert_allclose(pps_jacobian(n), num, atol=1e-7)
        pps = plane_to_pps(n, x[3])
        num = fd_jacobian(lambda p: np.r_[pps_to_plane(p)[0], pps_to_plane(p)[1]], pps)
        np.testing.assert_allclose(plane_jacobian(pps), num, atol=1e-8)
        np.testing.assert_allclose(pps_jacobian(n) @ plane_jacobian(pps), np.eye(3), atol=1e-12)
        np.testing.assert_allclose(pps_jacobian(n)[:, :3] @ n, 0.0, atol=1e-12)  # radial part ignored
    batch = rng.normal(size=(4, 3))
    np.testing.assert_allclose(pps_jacobian(batch)[2], pps_jacobian(batch[2]))


# --- orientation and transforms ----------------------------------------------------------------------------


def test_orientation_and_the_two_faces_of_a_wall() -> None:
    # A 0.2 m wall between x = 2 and x = 2.2, seen from a camera at x = 0 and one at x = 4.
    n_a, d_a = orient_plane(np.array([1.0, 0.0, 0.0]), 2.0, np.array([0.0, 0.0, 1.0]))
    n_b, d_b = orient_plane(np.array([1.0, 0.0, 0.0]), 2.2, np.array([4.0, 0.0, 1.0]))
    np.testing.assert_allclose(n_a, [-1, 0, 0])
    np.testing.assert_allclose(n_b, [1, 0, 0])
    assert d_a + d_b == pytest.approx(0.2)  # the thickness
    cov = np.diag([1e-4, 4e-4, 1e-4])
    flipped, fcov = flip_pps(plane_to_pps(n_b, d_b), cov)
    np.testing.assert_allclose(flipped[:2], plane_to_pps(n_a, d_a)[:2], atol=1e-12)
    assert flipped[2] - plane_to_pps(n_a, d_a)[2] == pytest.approx(-0.2)
    np.testing.assert_allclose(pps_to_plane(flipped)[0], -n_b, atol=1e-12)
    np.testing.assert_allclose(flip_pps(*flip_pps(plane_to_pps(n_b, d_b), cov))[0], plane_to_pps(n_b, d_b))
    np.testing.assert_allclose(fcov, cov)
    corr = np.array([[1e-4, 2e-5, 3e-5], [2e-5, 4e-4, 1e-5], [3e-5, 1e-5, 1e-4]])
    J = fd_jacobian(lambda p: flip_pps(p, corr)[0], np.array([1.2, 0.4, 1.0]))
    np.testing.assert_allclose(flip_pps(np.array([1.2, 0.4, 1.0]), corr)[1], J @ corr @ J.T, atol=1e-12)


def test_transform_plane_keeps_points_on_it_and_inverts() -> None:
    rng = np.random.default_rng(2)
    T = make_T(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    d = -1.7
    u, v = tangent_basis(n)
    pts = d * n + rng.normal(size=(10, 1)) * u + rng.normal(size=(10, 1)) * v
    n_w, d_w = transform_plane(T, n, d)
    np.testing.assert_allclose((pts @ T[:3, :3].T + T[:3, 3]) @ n_w, d_w, atol=1e-12)
    back = transform_plane(invert_T(T), n_w, d_w)
    np.testing.assert_allclose(back[0], n, atol=1e-12)
    assert float(back[1]) == pytest.approx(d)
    # Vectorized over planes.
    ns = np.stack([n, -n])
    np.testing.assert_allclose(transform_plane(T, ns, np.array([d, -d]))[1], [d_w, -d_w])


def test_transform_plane_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    T = make_T(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    n = np.array([0.6, -0.0, 0.8])
    d = -2.0
    J_plane, J_pose = transform_plane_jacobians(T, n, d)
    f_plane = lambda x: np.r_[transform_plane(T, x[:3], x[3])[0], transform_plane(T, x[:3], x[3])[1]]  # noqa: E731
    np.testing.assert_allclose(J_plane, fd_jacobian(f_plane, np.r_[n, d]), atol=1e-8)
    eps = 1e-6
    f_pose = lambda P: np.r_[transform_plane(P, n, d)[0], transform_plane(P, n, d)[1]]  # noqa: E731
    num = np.stack(
        [
            (f_pose(perturb_pose(T, eps * e)) - f_pose(perturb_pose(T, -eps * e))) / (2 * eps)
            for e in np.eye(6)
        ],
        axis=1,
    )
    np.testing.assert_allclose(J_pose, num, atol=1e-8)


def wall_camera() -> tuple[np.ndarray, np.ndarray, float]:
    """A camera at (1, 0.5, 1.2) looking along ≈ world +x at a wall 3 m away, slightly oblique: the wall's
    normal, oriented towards the camera, points along ≈ −x, azimuth 179.8° (next to the ±180° cut)."""
    R_look_x = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera z → world x
    T = make_T(so3_exp([0, 0, 5.5 * DEG]) @ so3_exp([0, 0.05, 0]) @ R_look_x, [1.0, 0.5, 1.2])
    n_c, d_c = orient_plane(np.array([0.1, 0.02, 1.0]) / np.linalg.norm([0.1, 0.02, 1.0]), 3.0, np.zeros(3))
    return T, n_c, float(d_c)


def test_world_pps_covariance_matches_monte_carlo_across_180() -> None:
    rng = np.random.default_rng(4)
    T, n_c, d_c = wall_camera()
    cov_nd = tangent_cov(n_c, 0.01, 0.02)
    cov_pose = np.diag([0.02, 0.03, 0.01, 0.004, 0.003, 0.01]) ** 2
    mean, cov = world_pps_from_camera_plane(T, n_c, d_c, cov_nd, cov_pose)
    np.testing.assert_allclose(mean, plane_to_pps(*transform_plane(T, n_c, d_c)))
    assert abs(mean[1]) > 179 * DEG  # the wrap is exercised: samples fall on both sides of ±180°
    poses = sample_poses(T, cov_pose, N_MC, rng)
    normals, offsets = sample_planes(n_c, d_c, cov_nd, N_MC, rng)
    n_w = np.einsum("nij,nj->ni", poses[:, :3, :3], normals)
    d_w = offsets + np.einsum("ni,ni->n", n_w, poses[:, :3, 3])
    samples = plane_to_pps(n_w, d_w)
    assert (samples[:, 1] > 0).any() and (samples[:, 1] < 0).any()
    assert_cov_close(circular_cov(samples, mean), cov, 0.05)


def test_world_pps_from_camera_pps_agrees_and_matches_monte_carlo() -> None:
    rng = np.random.default_rng(5)
    # A floor seen by a forward-looking camera: camera-frame normal ≈ −y, far from the camera-frame pole.
    T = make_T(so3_exp([0.3, -0.2, 1.0]), [0.5, 2.0, 1.0])
    pps_c = np.array([1.4, -1.5, -1.1])
    cov_pps_c = np.array([[1e-4, 2e-5, 1e-5], [2e-5, 2e-4, -1e-5], [1e-5, -1e-5, 4e-4]])
    cov_pose = np.diag([0.01, 0.01, 0.02, 0.002, 0.002, 0.004]) ** 2
    mean, cov = world_pps_from_camera_pps(T, pps_c, cov_pps_c, cov_pose)
    n_c, d_c = pps_to_plane(pps_c)
    J = plane_jacobian(pps_c)
    mean2, cov2 = world_pps_from_camera_plane(T, n_c, float(d_c), J @ cov_pps_c @ J.T, cov_pose)
    np.testing.assert_allclose(mean, mean2)
    np.testing.assert_allclose(cov, cov2)
    normals, offsets = pps_to_plane(pps_c + rng.multivariate_normal(np.zeros(3), cov_pps_c, N_MC))
    poses = sample_poses(T, cov_pose, N_MC, rng)
    n_w = np.einsum("nij,nj->ni", poses[:, :3, :3], normals)
    samples = plane_to_pps(n_w, offsets + np.einsum("ni,ni->n", n_w, poses[:, :3, 3]))
    assert_cov_close(circular_cov(samples, mean), cov, 0.05)


# --- plane fitting --------------------------------------------------------------------------------


def plane_points(n: np.ndarray, d: float, count: int, extent: float, sigma: float, rng: np.random.Generator):
    u, v = tangent_basis(n)
    centre = d * n + 0.4 * u - 0.2 * v  # the patch is off-centre: tilt and offset errors correlate
    a, b = rng.uniform(-extent, extent, (2, count, 1))
    return centre + a * u + b * v + rng.normal(scale=sigma, size=(count, 1)) * n


N_TRUE = np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])  # faces the camera at the origin
D_TRUE = -2.5


def test_fit_plane_recovers_exact_plane_oriented_to_the_viewpoint() -> None:
    rng = np.random.default_rng(6)
    pts = plane_points(N_TRUE, D_TRUE, 50, 1.0, 0.0, rng)
    fit = fit_plane(pts)
    np.testing.assert_allclose(fit.n, N_TRUE, atol=1e-12)
    assert fit.d == pytest.approx(D_TRUE) and fit.n_points == 50
    assert fit.sigma < 1e-12
    away = fit_plane(pts, viewpoint=-10 * N_TRUE)
    np.testing.assert_allclose(away.n, -N_TRUE, atol=1e-12)
    np.testing.assert_allclose(fit.cov @ np.r_[fit.n, 0.0], 0.0, atol=1e-20)  # no radial normal variance


def test_fit_plane_covariance_shrinks_like_one_over_n() -> None:
    rng = np.random.default_rng(7)
    fits = [
        fit_plane(plane_points(N_TRUE, D_TRUE, n, 1.0, 0.01, rng), noise_sigma=0.01)
        for n in (400, 1600, 6400)
    ]
    traces = np.array([np.trace(f.cov) for f in fits])
    np.testing.assert_allclose(traces[:-1] / traces[1:], 4.0, rtol=0.1)
    estimated = fit_plane(plane_points(N_TRUE, D_TRUE, 6400, 1.0, 0.01, rng))
    assert estimated.sigma == pytest.approx(0.01, rel=0.05)
    assert np.trace(estimated.cov) == pytest.approx(traces[-1], rel=0.15)


def test_fit_plane_covariance_matches_scatter_of_repeated_fits() -> None:
    rng = np.random.default_rng(8)
    sigma, count = 0.01, 100
    fits = [fit_plane(plane_points(N_TRUE, D_TRUE, count, 0.8, sigma, rng)) for _ in range(4000)]
    # Compare in the minimal coordinates (tilts along the true tangent basis, offset), where Σ is regular.
    u, v = tangent_basis(N_TRUE)
    G = np.stack([np.r_[u, 0.0], np.r_[v, 0.0], [0.0, 0.0, 0.0, 1.0]])
    params = np.array([G @ np.r_[f.n, f.d] for f in fits])
    pred = np.mean([G @ f.cov @ G.T for f in fits], axis=0)
    assert_whitened_close(np.cov(params.T), pred, 0.1)
    # The PPS covariance is the same uncertainty seen through the PPS Jacobian.
    emp_pps = circular_cov(np.array([f.pps for f in fits]), plane_to_pps(N_TRUE, D_TRUE))
    assert_whitened_close(emp_pps, np.mean([f.pps_cov for f in fits], axis=0), 0.1)
    known = fit_plane(plane_points(N_TRUE, D_TRUE, count, 0.8, sigma, rng), noise_sigma=sigma)
    assert known.sigma == sigma
    assert_whitened_close(G @ known.cov @ G.T, pred, 0.3)  # same geometry statistics, another draw


def test_fit_vertical_plane_across_180_matches_repeated_fits() -> None:
    rng = np.random.default_rng(9)
    n = np.array([np.cos(179.9 * DEG), np.sin(179.9 * DEG), 0.0])  # wall facing −x, seen from x < 2
    d, sigma = float(n @ [2.0, 0.0, 0.0]), 0.02
    viewpoint = np.array([0.0, 0.3, 1.2])

    def wall_points(count: int) -> np.ndarray:
        u = np.array([-n[1], n[0], 0.0])
        a = rng.uniform(-1.5, 0.5, (count, 1))
        z = rng.uniform(0.0, 2.5, (count, 1))
        return d * n + a * u + z * np.array([0, 0, 1.0]) + rng.normal(scale=sigma, size=(count, 1)) * n

    fits = [fit_vertical_plane(wall_points(40), viewpoint) for _ in range(3000)]
    assert all(abs(f.n[2]) < 1e-15 and f.n @ viewpoint > f.d for f in fits)
    samples = np.array([f.pps for f in fits])
    assert (samples[:, 1] > 0).any() and (samples[:, 1] < 0).any()
    emp = circular_cov(samples[:, 1:], np.array([179.9 * DEG, d]), azimuth_index=0)
    pred = np.mean([f.pps_cov for f in fits], axis=0)
    np.testing.assert_allclose(pred[0], 0.0, atol=1e-20)
    assert_cov_close(emp, pred[1:, 1:], 0.08)
    # With a known noise it is the closed-form line regression r = δφ·a − δd, a = u·x, in the (x, y) plane.
    pts = wall_points(80)
    fit = fit_vertical_plane(pts, viewpoint, noise_sigma=sigma)
    a = pts @ np.array([-fit.n[1], fit.n[0], 0.0])
    s_aa = np.sum((a - a.mean()) ** 2)
    closed = sigma**2 * np.array(
        [[1 / s_aa, a.mean() / s_aa], [a.mean() / s_aa, 1 / len(a) + a.mean() ** 2 / s_aa]]
    )
    np.testing.assert_allclose(fit.pps_cov[1:, 1:], closed, rtol=1e-9)
