"""Noisy poses with the 6×6 covariance (DESIGN.md convention) each error was actually drawn from.

- `exact`: the ground truth, no covariance (None: nothing was estimated, nothing is uncertain).
- `amcl-like`: a planar (x, y, yaw) error of covariance Σ₃ (per axis amcl_sigma_xy and
  amcl_sigma_yaw_deg, scaled by a slowly varying factor as a particle filter's spread varies) is
  mapped into the camera's 6×6 through the lever arm by pipelines.core.pose_uncertainty
  .amcl_to_pose_covariance, with the mount's small z and tilt errors. The error is
  ξ_k = L_k z_k, L_k L_kᵀ = Σ_k, where z_k is a unit Gauss-Markov process (time constant
  amcl_correlation_s): smooth like a real localizer's, and exactly N(0, Σ_k) at every frame.
- `drifting`: a random walk ξ_k = ξ_{k−1} + w_k with w_k ~ N(0, Q_k), Q_k the planar random-walk
  increment over the frame interval mapped through the lever arm; the stored covariance
  P_k = P_0 + Σ Q_i grows without bound, as odometry without loop closures does.

The noisy pose is perturb_pose(T_true, ξ), so pose_difference(T_noisy, T_true) = ξ exactly and the
NEES ξᵀ P⁻¹ ξ follows χ²(6).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pipelines.core.pose_uncertainty import amcl_to_pose_covariance
from pipelines.core.se3 import perturb_poses
from pipelines.synth.trajectory import Trajectory


def _sqrt_psd(C: np.ndarray) -> np.ndarray:
    """A matrix square root L with L Lᵀ = C of a (possibly singular) covariance."""
    w, V = np.linalg.eigh(C)
    return V * np.sqrt(np.clip(w, 0, None))


def _camera_covariances(
    traj: Trajectory, cov_xyyaw: np.ndarray, sigma_z: float, sigma_tilt: float
) -> np.ndarray:
    """(N, 6, 6) camera covariances from per-frame planar covariances (N, 3, 3)."""
    return np.array(
        [
            amcl_to_pose_covariance(x, y, yaw, c, Tbc, sigma_z=sigma_z, sigma_tilt=sigma_tilt)[1]
            for (x, y, yaw), c, Tbc in zip(traj.base, cov_xyyaw, traj.T_base_cam, strict=True)
        ]
    )


def noisy_poses(traj: Trajectory, config: dict, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
    """(N, 4, 4) noisy T_world_cam and (N, 6, 6) covariances (None for `exact`)."""
    model = config["poses"]
    if model == "exact":
        return traj.T_world_cam.copy(), None
    rng = np.random.default_rng(seed)
    n = len(traj)
    dt = float(np.median(np.diff(traj.timestamps))) if n > 1 else 1.0
    sigma_z, sigma_tilt = config["z_sigma_m"], np.radians(config["tilt_sigma_deg"])
    if model == "amcl-like":
        g = gaussian_filter1d(rng.standard_normal(n), max(5.0 / dt, 1.0))
        spread = np.exp(0.35 * g / max(float(g.std()), 1e-12))  # the filter's confidence wanders ×0.5 … ×2
        base = np.diag([config["amcl_sigma_xy"] ** 2] * 2 + [np.radians(config["amcl_sigma_yaw_deg"]) ** 2])
        cov = _camera_covariances(traj, spread[:, None, None] ** 2 * base, sigma_z, sigma_tilt)
        a = np.exp(-dt / config["amcl_correlation_s"])
        z = np.empty((n, 6))
        z[0] = rng.standard_normal(6)
        for k in range(1, n):
            z[k] = a * z[k - 1] + np.sqrt(1 - a * a) * rng.standard_normal(6)
        xi = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), z)
    else:  # drifting
        q = np.diag(
            [config["drift_xy_per_sqrt_s"] ** 2 * dt] * 2
            + [np.radians(config["drift_yaw_deg_per_sqrt_s"]) ** 2 * dt]
        )
        steps = _camera_covariances(traj, np.broadcast_to(q, (n, 3, 3)), 0.0, 0.0)
        x, y, yaw = traj.base[0]
        p0 = amcl_to_pose_covariance(
            x, y, yaw, q, traj.T_base_cam[0], sigma_z=sigma_z, sigma_tilt=sigma_tilt
        )[1]
        cov = p0 + np.cumsum(steps, axis=0) - steps[0]
        w = np.einsum("nij,nj->ni", np.array([_sqrt_psd(s) for s in steps]), rng.standard_normal((n, 6)))
        w[0] = np.linalg.cholesky(p0) @ rng.standard_normal(6)
        xi = np.cumsum(w, axis=0)
    return perturb_poses(traj.T_world_cam, xi), cov
