"""Pose covariance in the DESIGN.md convention and its first-order propagation.

A pose T_world_cam = (R, t) with estimate (R̂, t̂) is perturbed as t = t̂ + δt, R = Exp(δφ)·R̂
(se3.perturb_pose); its covariance is the 6×6 covariance of ξ = [δt, δφ], both in the world frame.
Every rule below is the Jacobian of a function with respect to ξ, so Σ_out = J Σ Jᵀ; docs/geometry.md
derives them.
"""

from __future__ import annotations

import numpy as np

from pipelines.core.se3 import hat, make_T, perturb_poses, pose_differences, so3_exp


def isotropic_pose_covariance(sigma_t: float, sigma_rot: float) -> np.ndarray:
    """The `--pose-sigma` noise model: independent world-frame errors, σ_t (m) per axis and σ_rot (rad)."""
    return np.diag([sigma_t**2] * 3 + [sigma_rot**2] * 3)


def point_jacobian_pose(T: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    """(..., 3, 6) Jacobian of p_w = R p_c + t with respect to ξ = [δt, δφ]: [I, −[R p_c]×]."""
    rp = np.asarray(points_cam, dtype=float) @ T[:3, :3].T
    J = np.zeros((*rp.shape[:-1], 3, 6))
    J[..., :, :3] = np.eye(3)
    J[..., :, 3:] = -hat(rp)
    return J


def point_jacobian_point(T: np.ndarray) -> np.ndarray:
    """3×3 Jacobian of p_w = R p_c + t with respect to the camera-frame point: R."""
    return np.asarray(T, dtype=float)[:3, :3].copy()


def propagate_point_covariance(
    T: np.ndarray, points_cam: np.ndarray, cov_pose: np.ndarray, cov_points: np.ndarray | None = None
) -> np.ndarray:
    """(..., 3, 3) world-frame covariance of points: J_ξ Σ_pose J_ξᵀ + R Σ_p Rᵀ (independent errors)."""
    J = point_jacobian_pose(T, points_cam)
    cov = J @ cov_pose @ np.swapaxes(J, -1, -2)
    if cov_points is not None:
        R = T[:3, :3]
        cov = cov + R @ np.asarray(cov_points, dtype=float) @ R.T
    return cov


def compose_jacobians(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """6×6 Jacobians of ξ(T_a·T_b) with respect to ξ_a and ξ_b.

    J_a = [[I, −[R_a t_b]×], [0, I]] (a rotation of T_a swings T_b's translation: the lever arm),
    J_b = diag(R_a, R_a) (T_b's world-frame errors are expressed in T_a's frame). This is the SE(3)
    adjoint rule rewritten for the decoupled translation/left-rotation perturbation of DESIGN.md.
    """
    R_a = T_a[:3, :3]
    J_a = np.eye(6)
    J_a[:3, 3:] = -hat(R_a @ T_b[:3, 3])
    J_b = np.zeros((6, 6))
    J_b[:3, :3] = R_a
    J_b[3:, 3:] = R_a
    return J_a, J_b


def compose_covariance(
    T_a: np.ndarray,
    cov_a: np.ndarray,
    T_b: np.ndarray,
    cov_b: np.ndarray,
    cov_ab: np.ndarray | None = None,
) -> np.ndarray:
    """Covariance of T_a·T_b from those of T_a and T_b; cov_ab = E[ξ_a ξ_bᵀ] when they are correlated."""
    J_a, J_b = compose_jacobians(T_a, T_b)
    cov = J_a @ cov_a @ J_a.T + J_b @ cov_b @ J_b.T
    if cov_ab is not None:
        cross = J_a @ cov_ab @ J_b.T
        cov = cov + cross + cross.T
    return cov


def inverse_jacobian(T: np.ndarray) -> np.ndarray:
    """6×6 Jacobian of ξ(T⁻¹) with respect to ξ(T): [[−Rᵀ, −Rᵀ[t]×], [0, −Rᵀ]]."""
    Rt = T[:3, :3].T
    J = np.zeros((6, 6))
    J[:3, :3] = -Rt
    J[:3, 3:] = -Rt @ hat(T[:3, 3])
    J[3:, 3:] = -Rt
    return J


def inverse_covariance(T: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Covariance of T⁻¹ (e.g. cam_from_world) from the covariance of T."""
    J = inverse_jacobian(T)
    return J @ cov @ J.T


def amcl_to_pose_covariance(
    x: float,
    y: float,
    yaw: float,
    cov_xyyaw: np.ndarray,
    T_base_cam: np.ndarray,
    *,
    base_height: float = 0.0,
    sigma_z: float = 0.0,
    sigma_tilt: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """T_world_cam and its 6×6 covariance from a planar robot's AMCL pose (x, y, yaw) and 3×3 covariance.

    The base pose is T_world_base = (Rz(yaw), [x, y, base_height]); the camera is fixed on it by
    T_base_cam. A yaw error rotates about world z, which is the δφ_z of the left perturbation, and moves
    the camera by δyaw · e_z × l through the world-frame lever arm l = Rz(yaw) t_base_cam. AMCL knows
    nothing of z, roll and pitch; sigma_z and sigma_tilt (independent, in the base pose) keep the result
    invertible when a Mahalanobis distance or NEES needs it.
    """
    T_world_base = make_T(so3_exp([0.0, 0.0, yaw]), [x, y, base_height])
    E = np.zeros((6, 3))  # (δx, δy, δyaw) → ξ_base
    E[0, 0] = E[1, 1] = E[5, 2] = 1.0
    cov_base = E @ np.asarray(cov_xyyaw, dtype=float) @ E.T
    cov_base[2, 2] += sigma_z**2
    cov_base[3, 3] += sigma_tilt**2
    cov_base[4, 4] += sigma_tilt**2
    T_world_cam = T_world_base @ T_base_cam
    return T_world_cam, compose_covariance(T_world_base, cov_base, T_base_cam, np.zeros((6, 6)))


def sample_poses(T: np.ndarray, cov: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 4, 4) poses perturb_pose(T, ξ) with ξ ~ N(0, cov); cov may be singular (eigh sampling)."""
    deltas = rng.multivariate_normal(np.zeros(6), cov, size=n, method="eigh")
    return perturb_poses(T, deltas)


def nees(T_est: np.ndarray, T_true: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Normalized estimation error squared ξᵀ Σ⁻¹ ξ, ξ = pose_difference(T_true, T_est); batched.

    For a consistent estimator the values follow χ²(6): their mean is ≈ 6. T_est and T_true are (4, 4)
    or (N, 4, 4); cov is (6, 6) or (N, 6, 6). Returns shape (N,).
    """
    xi = pose_differences(T_true, T_est)
    cov = np.broadcast_to(np.asarray(cov, dtype=float), (len(xi), 6, 6))
    return np.einsum("ni,ni->n", xi, np.linalg.solve(cov, xi[..., None])[..., 0])


def random_walk_difference_covariance(
    fit_a: np.ndarray, pose_a: np.ndarray, fit_b: np.ndarray, pose_b: np.ndarray
) -> np.ndarray:
    """Covariance of a − b for two estimates of one quantity whose errors are a fit part (independent) plus
    a pose part from a random-walk (drifting, odometry-like) localization error. Such an error at the later
    time is the earlier one plus what accumulated since, so the pose parts share the smaller of the two
    covariances and their difference keeps only the accumulated part: Σ_fa + Σ_fb + |Σ_pb − Σ_pa|₊ (the
    larger pose covariance less the smaller, by trace, negative eigenvalues clipped)."""
    small, large = sorted((pose_a, pose_b), key=np.trace)
    w, V = np.linalg.eigh(0.5 * ((large - small) + (large - small).T))
    return fit_a + fit_b + (V * np.clip(w, 0.0, None)) @ V.T


def pose_errors_accumulate(covs: list[np.ndarray | None], min_growth: float = 4.0) -> bool:
    """Whether a trajectory's pose covariances grow as a drifting (random-walk) localizer's do: the trace
    never falls from one frame to the next by more than 1 % in 95 % of steps, and it ends at least
    `min_growth` times where it started. A localizer against a map (AMCL) keeps its covariance bounded."""
    traces = np.array([np.trace(c) for c in covs if c is not None])
    if len(traces) < 3 or traces[0] <= 0:
        return False
    rising = np.mean(np.diff(traces) >= -0.01 * traces[:-1])
    return bool(rising >= 0.95 and traces[-1] >= min_growth * traces[0])
