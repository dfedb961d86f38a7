"""Planes, the Plane Parameter Space (PPS) of Sigma-FP, and plane fitting with its uncertainty.

Plane convention: unit normal n and signed offset d with n·x = d. The normal is *oriented*: it points
to the side the plane was observed from (the camera lies in n·x > d), and d is never flipped to be
non-negative, because the orientation tells the two faces of a wall apart (their normals are opposite
and their offsets add up to the wall thickness). In a camera frame an observed plane therefore has
d < 0 (the camera is at the origin, on the positive side).

PPS: θ = arccos(n_z) (π/2 for walls), φ = atan2(n_y, n_x) circular in (−π, π], d. It is singular at the
poles (floor, ceiling), where φ is undefined, so keep camera-frame uncertainties over (n, d) (4×4, rank 3)
rather than in a camera-frame PPS, whose pole is the optical axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipelines.core.angles import wrap_angle
from pipelines.core.se3 import hat

# --- circular azimuth -------------------------------------------------------------------------------


def azimuth_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Circular difference a − b in (−π, π]: +179° and −179° are 2° apart."""
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def circular_mean(angles: np.ndarray, weights: np.ndarray | None = None, axis: int = -1) -> np.ndarray:
    """Weighted circular mean atan2(Σ w sin a, Σ w cos a) in (−π, π]."""
    angles = np.asarray(angles, dtype=float)
    w = np.ones_like(angles) if weights is None else np.broadcast_to(weights, angles.shape)
    return wrap_angle(np.arctan2((w * np.sin(angles)).sum(axis), (w * np.cos(angles)).sum(axis)))


def pps_difference(x: np.ndarray, y: np.ndarray, azimuth_index: int = 1) -> np.ndarray:
    """x − y for PPS vectors (..., k) with the azimuth component differenced circularly."""
    delta = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    delta[..., azimuth_index] = wrap_angle(delta[..., azimuth_index])
    return delta


def pps_mahalanobis_sq(
    x1: np.ndarray, cov1: np.ndarray, x2: np.ndarray, cov2: np.ndarray, azimuth_index: int = 1
) -> np.ndarray:
    """Squared Mahalanobis distance δᵀ(Σ₁ + Σ₂)⁻¹δ of two independent PPS Gaussians; χ²(k) when both
    estimate the same plane (the gate for associating a wall patch with a wall)."""
    delta = pps_difference(x1, x2, azimuth_index)
    S = np.asarray(cov1, dtype=float) + np.asarray(cov2, dtype=float)
    return np.einsum("...i,...i->...", delta, np.linalg.solve(S, delta[..., None])[..., 0])


def pps_bhattacharyya(
    x1: np.ndarray, cov1: np.ndarray, x2: np.ndarray, cov2: np.ndarray, azimuth_index: int = 1
) -> np.ndarray:
    """Bhattacharyya distance ⅛ δᵀΣ⁻¹δ + ½ ln(|Σ| / √(|Σ₁||Σ₂|)), Σ = (Σ₁ + Σ₂)/2, azimuth circular."""
    cov1, cov2 = np.asarray(cov1, dtype=float), np.asarray(cov2, dtype=float)
    S = 0.5 * (cov1 + cov2)
    delta = pps_difference(x1, x2, azimuth_index)
    maha = np.einsum("...i,...i->...", delta, np.linalg.solve(S, delta[..., None])[..., 0])
    logdet = np.linalg.slogdet(S)[1] - 0.5 * (np.linalg.slogdet(cov1)[1] + np.linalg.slogdet(cov2)[1])
    return maha / 8.0 + 0.5 * logdet


def fuse_pps(means: np.ndarray, covs: np.ndarray, azimuth_index: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Product of Gaussians (information form) of k PPS estimates (k, m), (k, m, m); wrap-safe.

    Azimuths are unwrapped around their information-weighted circular mean before fusing, so a wall
    seen at +179° and at −179° fuses to ±180°, not to 0°.
    """
    means = np.array(means, dtype=float)
    covs = np.asarray(covs, dtype=float)
    az = means[:, azimuth_index]
    ref = circular_mean(az, 1.0 / covs[:, azimuth_index, azimuth_index])
    means[:, azimuth_index] = ref + azimuth_difference(az, ref)
    info = np.linalg.inv(covs)
    info_sum = info.sum(axis=0)
    mean = np.linalg.solve(info_sum, np.einsum("kij,kj->i", info, means))
    mean[azimuth_index] = wrap_angle(mean[azimuth_index])
    return mean, np.linalg.inv(info_sum)


# --- PPS conversions ----------------------------------------------------------------------------------


def plane_to_pps(n: np.ndarray, d: np.ndarray | float) -> np.ndarray:
    """(..., 3) PPS (θ, φ, d) of planes (n, d); θ = atan2(√(n_x²+n_y²), n_z) = arccos(n_z) for unit n."""
    n = np.asarray(n, dtype=float)
    theta = np.arctan2(np.hypot(n[..., 0], n[..., 1]), n[..., 2])
    phi = wrap_angle(np.arctan2(n[..., 1], n[..., 0]))
    return np.stack(np.broadcast_arrays(theta, phi, np.asarray(d, dtype=float)), axis=-1)


def pps_to_plane(pps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (..., 3) and offsets (...) of PPS vectors (..., 3)."""
    pps = np.asarray(pps, dtype=float)
    theta, phi = pps[..., 0], pps[..., 1]
    n = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    return n, pps[..., 2].copy()


def pps_jacobian(n: np.ndarray) -> np.ndarray:
    """(..., 3, 4) Jacobian ∂(θ, φ, d)/∂(n, d). Scale-invariant in n, so it ignores radial (non-unit)
    components of a normal's covariance; singular at the poles (n_x = n_y = 0)."""
    n = np.asarray(n, dtype=float)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    rho2 = x**2 + y**2
    rho, r2 = np.sqrt(rho2), rho2 + z**2
    J = np.zeros((*n.shape[:-1], 3, 4))
    J[..., 0, 0] = z * x / (rho * r2)
    J[..., 0, 1] = z * y / (rho * r2)
    J[..., 0, 2] = -rho / r2
    J[..., 1, 0] = -y / rho2
    J[..., 1, 1] = x / rho2
    J[..., 2, 3] = 1.0
    return J


def plane_jacobian(pps: np.ndarray) -> np.ndarray:
    """(..., 4, 3) Jacobian ∂(n, d)/∂(θ, φ, d) of pps_to_plane."""
    pps = np.asarray(pps, dtype=float)
    st, ct, sp, cp = np.sin(pps[..., 0]), np.cos(pps[..., 0]), np.sin(pps[..., 1]), np.cos(pps[..., 1])
    J = np.zeros((*pps.shape[:-1], 4, 3))
    J[..., 0, 0], J[..., 1, 0], J[..., 2, 0] = ct * cp, ct * sp, -st
    J[..., 0, 1], J[..., 1, 1] = -st * sp, st * cp
    J[..., 3, 2] = 1.0
    return J


def orient_plane(
    n: np.ndarray, d: np.ndarray | float, viewpoint: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Flip (n, d) → (−n, −d) where needed so that viewpoint lies on the positive side, n·v ≥ d."""
    n, d = np.asarray(n, dtype=float), np.asarray(d, dtype=float)
    s = np.where(n @ np.asarray(viewpoint, dtype=float) - d < 0.0, -1.0, 1.0)
    return n * s[..., None], d * s


def flip_pps(pps: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same plane with the opposite orientation: (π − θ, φ + π, −d), covariance D Σ D with
    D = diag(−1, 1, −1). Used to compare one face of a wall with the other, seen from the other room."""
    pps = np.asarray(pps, dtype=float)
    out = np.stack([np.pi - pps[..., 0], wrap_angle(pps[..., 1] + np.pi), -pps[..., 2]], axis=-1)
    D = np.array([-1.0, 1.0, -1.0])
    return out, np.asarray(cov, dtype=float) * D[:, None] * D[None, :]


# --- rigid transforms of planes ------------------------------------------------------------------------


def transform_plane(T: np.ndarray, n: np.ndarray, d: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Plane (n, d) of frame c expressed in frame w, for T = T_w_c: n_w = R n, d_w = d + n_w·t."""
    n_w = np.asarray(n, dtype=float) @ T[:3, :3].T
    return n_w, np.asarray(d, dtype=float) + n_w @ T[:3, 3]


def transform_plane_jacobians(T: np.ndarray, n: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of transform_plane: 4×4 w.r.t. (n, d), [[R, 0], [tᵀR, 1]], and 4×6 w.r.t. ξ = [δt, δφ],
    [[0, −[n_w]×], [n_wᵀ, (n_w × t)ᵀ]]."""
    R, t = T[:3, :3], T[:3, 3]
    n_w = R @ np.asarray(n, dtype=float)
    J_plane = np.zeros((4, 4))
    J_plane[:3, :3] = R
    J_plane[3, :3] = t @ R
    J_plane[3, 3] = 1.0
    J_pose = np.zeros((4, 6))
    J_pose[:3, 3:] = -hat(n_w)
    J_pose[3, :3] = n_w
    J_pose[3, 3:] = np.cross(n_w, t)
    return J_plane, J_pose


def world_pps_from_camera_plane(
    T_world_cam: np.ndarray, n_c: np.ndarray, d_c: float, cov_nd_c: np.ndarray, cov_pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World PPS mean and 3×3 covariance of a camera-frame plane with 4×4 (n, d) covariance, adding the
    6×6 pose covariance (independent): Σ = A Σ_c Aᵀ + B Σ_ξ Bᵀ, A = J_pps J_plane, B = J_pps J_pose."""
    n_w, d_w = transform_plane(T_world_cam, n_c, d_c)
    J_plane, J_pose = transform_plane_jacobians(T_world_cam, n_c, d_c)
    J_pps = pps_jacobian(n_w)
    A, B = J_pps @ J_plane, J_pps @ J_pose
    return plane_to_pps(n_w, d_w), A @ cov_nd_c @ A.T + B @ cov_pose @ B.T


def world_pps_from_camera_pps(
    T_world_cam: np.ndarray, pps_c: np.ndarray, cov_pps_c: np.ndarray, cov_pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """As world_pps_from_camera_plane, for a camera-frame plane given in PPS with a 3×3 covariance."""
    n_c, d_c = pps_to_plane(pps_c)
    J = plane_jacobian(pps_c)
    return world_pps_from_camera_plane(T_world_cam, n_c, float(d_c), J @ cov_pps_c @ J.T, cov_pose)


# --- plane fitting ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlaneFit:
    """A least-squares plane n·x = d and the covariance of its parameters (not the points' spread).

    cov is 4×4 over (n, d): rank 3 for fit_plane (n moves only in its tangent plane), rank 2 for
    fit_vertical_plane (n moves only about z). sigma is the point-to-plane noise used for it.
    """

    n: np.ndarray
    d: float
    cov: np.ndarray
    sigma: float
    n_points: int

    @property
    def pps(self) -> np.ndarray:
        """(θ, φ, d) of the plane."""
        return plane_to_pps(self.n, self.d)

    @property
    def pps_cov(self) -> np.ndarray:
        """3×3 PPS covariance (singular at the poles; zero θ variance for vertical fits)."""
        J = pps_jacobian(self.n)
        return J @ self.cov @ J.T


def tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v with (u, v, n) orthonormal and right-handed."""
    n = np.asarray(n, dtype=float)
    a = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _fit_covariance(
    X: np.ndarray, n: np.ndarray, d: float, dirs: list[np.ndarray], noise_sigma: float | None
) -> tuple[np.ndarray, float]:
    """σ² (JᵀJ)⁻¹ of the point-to-plane residuals r = n·x − d in the minimal parameters
    (n + Σ αᵢ dirᵢ, d + δd), mapped to a 4×4 covariance over (n, d)."""
    J = np.column_stack([X @ u for u in dirs] + [-np.ones(len(X))])
    k = J.shape[1]
    if noise_sigma is None:
        r = X @ n - d
        sigma = float(np.sqrt(r @ r / (len(X) - k)))
    else:
        sigma = float(noise_sigma)
    cov_min = sigma**2 * np.linalg.inv(J.T @ J)
    G = np.zeros((4, k))
    for i, u in enumerate(dirs):
        G[:3, i] = u
    G[3, -1] = 1.0
    return G @ cov_min @ G.T, sigma


def fit_plane(
    points: np.ndarray, *, viewpoint: np.ndarray | None = None, noise_sigma: float | None = None
) -> PlaneFit:
    """Least-squares plane through (N ≥ 4, 3) points, oriented towards viewpoint (default: the origin,
    i.e. the camera for camera-frame points). The covariance comes from the point-to-plane cost:
    σ² (JᵀJ)⁻¹, with σ² from the residuals unless noise_sigma is given; it shrinks like 1/N."""
    X = np.asarray(points, dtype=float)
    c = X.mean(axis=0)
    _, vecs = np.linalg.eigh((X - c).T @ (X - c))
    n, d = orient_plane(vecs[:, 0], float(vecs[:, 0] @ c), np.zeros(3) if viewpoint is None else viewpoint)
    cov, sigma = _fit_covariance(X, n, float(d), [vecs[:, 1], vecs[:, 2]], noise_sigma)
    return PlaneFit(n, float(d), cov, sigma, len(X))


def fit_vertical_plane(
    points: np.ndarray, viewpoint: np.ndarray, *, noise_sigma: float | None = None
) -> PlaneFit:
    """Atlanta-world wall: least-squares plane with a horizontal normal through world-frame points (N ≥ 3),
    oriented towards viewpoint (the camera centre). The normal moves only along u = e_z × n, by δφ, so
    pps_cov[1:, 1:] is the regular 2×2 (φ, d) covariance and the θ row and column are zero."""
    X = np.asarray(points, dtype=float)
    c = X.mean(axis=0)
    Y = X[:, :2] - c[:2]
    _, vecs = np.linalg.eigh(Y.T @ Y)
    n0 = np.array([vecs[0, 0], vecs[1, 0], 0.0])
    n, d = orient_plane(n0, float(n0 @ c), viewpoint)
    u = np.array([-n[1], n[0], 0.0])
    cov, sigma = _fit_covariance(X, n, float(d), [u], noise_sigma)
    return PlaneFit(n, float(d), cov, sigma, len(X))


# --- additions for the floor plan (Sigma-FP) --------------------------------------------------------------


def world_pps_jacobians(
    T_world_cam: np.ndarray, n_c: np.ndarray, d_c: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World PPS of a camera-frame plane and the two 3×4 / 3×6 Jacobians A = ∂pps/∂(n_c, d_c) and
    B = ∂pps/∂ξ of world_pps_from_camera_plane, for callers that keep the fit and pose parts apart
    (e.g. to fuse pose errors that are correlated over time differently from independent fit errors)."""
    n_w, d_w = transform_plane(T_world_cam, n_c, d_c)
    J_plane, J_pose = transform_plane_jacobians(T_world_cam, n_c, d_c)
    J_pps = pps_jacobian(n_w)
    return plane_to_pps(n_w, d_w), J_pps @ J_plane, J_pps @ J_pose


def shift_pps_origin(pps: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same plane with its offset measured from the point `delta` (in the frame of `pps`) instead
    of the origin: (θ, φ, d − n·δ), and the 3×3 Jacobian J of that map (Σ' = J Σ Jᵀ to first order).

    J is the identity but for its last row, ∂(d − n·δ)/∂(θ, φ, d): the offset's sensitivity to the
    normal grows with the lever arm |δ|, which is why a plane's offset from a far origin is uncertain
    when its normal is. det J = 1, so Bhattacharyya distances are unchanged by the shift."""
    pps = np.asarray(pps, dtype=float)
    n, d = pps_to_plane(pps)
    p = np.asarray(delta, dtype=float)
    J = np.eye(3)
    J[2, :2] = -(plane_jacobian(pps)[:3, :2].T @ p)  # ∂(−n·δ)/∂(θ, φ)
    out = pps.copy()
    out[2] = d - n @ p
    return out, J


def pps_depth_behind(pps: np.ndarray, cov: np.ndarray, point: np.ndarray) -> tuple[float, float]:
    """How far `point` lies behind the oriented plane, d − n·p (positive on the side away from the
    observer), and its first-order variance from the 3×3 PPS covariance.

    For the two faces A, B of one wall and a point c inside it, (d_A − n_A·c) + (d_B − n_B·c) is the
    wall's thickness at c (= d_A + d_B when the faces are exactly antiparallel)."""
    shifted, J = shift_pps_origin(pps, point)
    return float(shifted[2]), float(J[2] @ np.asarray(cov, dtype=float) @ J[2])


# A spread whose second principal variance is below this share of the first is a line (or a point):
# the points leave the plane's rotation about that line undetermined (1 mm across 10 m is ~1e-8).
_MIN_SPREAD_RATIO = 1e-8


class DegeneratePlaneError(ValueError):
    """The points do not determine a plane: fewer than 3, coincident or collinear (rank-deficient
    spread), so the fit's information matrix is singular and there is no covariance to give."""


def depth_quantization_variance(depth_m: np.ndarray, step_m: float, step_per_m2: float = 0.0) -> float:
    """Mean variance of the depth quantization error of points at depths z: uniform over one step, Δ²/12,
    with Δ the larger of the stored depth's step (1/depth_scale) and a disparity sensor's step
    `step_per_m2`·z², which grows with range. It is the depth noise that survives when every point of
    a patch reads the same quantized value and the residuals are zero."""
    z = np.asarray(depth_m, dtype=float)
    step = np.maximum(step_m, step_per_m2 * z**2)
    return float(np.mean(step**2) / 12.0)


def fit_plane_moments(
    points: np.ndarray,
    *,
    viewpoint: np.ndarray | None = None,
    noise_sigma: float | None = None,
    sensor_var: float = 0.0,
    sigma_floor: float = 0.0,
) -> PlaneFit:
    """fit_plane computed from the points' first and second moments only (the same PlaneFit): with
    S = Σ xxᵀ and s = Σ x, JᵀJ = [[uᵀSu, uᵀSv, −u·s], [vᵀSu, vᵀSv, −v·s], [−u·s, −v·s, N]] and the
    residual sum of squares is the smallest eigenvalue of the centred scatter, so the cost is one 3×3
    product over the points instead of an N×3 Jacobian (the per-frame wall patches use it).

    Unless noise_sigma is given, σ² = max(σ²_residual + sensor_var, sigma_floor²): the sensor's own
    variance (e.g. depth_quantization_variance) is added because residuals cannot see an error that
    all points share — a patch whose points all read one quantized depth has zero residual — so with
    sensor_var > 0 the covariance is never zero. Three points fit exactly (no residual degrees of
    freedom: σ² comes from the sensor alone). Raises DegeneratePlaneError for fewer than 3 points or
    a rank-deficient spread (coincident or collinear points)."""
    X = np.asarray(points, dtype=float)
    N = len(X)
    if N < 3:
        raise DegeneratePlaneError(f"{N} points do not determine a plane")
    s = X.sum(axis=0)
    S = X.T @ X
    c = s / N
    w, vecs = np.linalg.eigh(S - N * np.outer(c, c))
    if not w[2] > 0.0 or w[1] <= _MIN_SPREAD_RATIO * w[2]:
        raise DegeneratePlaneError("the points are coincident or collinear")
    n, d = orient_plane(vecs[:, 0], float(vecs[:, 0] @ c), np.zeros(3) if viewpoint is None else viewpoint)
    u, v = vecs[:, 1], vecs[:, 2]
    if noise_sigma is None:
        residual_var = max(w[0], 0.0) / (N - 3) if N > 3 else 0.0
        sigma = float(max(np.sqrt(residual_var + sensor_var), sigma_floor))
    else:
        sigma = float(noise_sigma)
    JtJ = np.array([
        [u @ S @ u, u @ S @ v, -u @ s],
        [v @ S @ u, v @ S @ v, -v @ s],
        [-u @ s, -v @ s, float(N)],
    ])  # fmt: skip
    G = np.zeros((4, 3))
    G[:3, 0], G[:3, 1], G[3, 2] = u, v, 1.0
    cov = G @ (sigma**2 * np.linalg.inv(JtJ)) @ G.T
    return PlaneFit(n, float(d), 0.5 * (cov + cov.T), sigma, N)


def is_positive_definite(cov: np.ndarray) -> bool:
    """Whether a covariance is finite, symmetric and positive definite (it has a Cholesky factor), i.e.
    safe to invert as an information matrix."""
    cov = np.asarray(cov, dtype=float)
    if not np.all(np.isfinite(cov)) or np.abs(cov - cov.T).max() > 1e-9 * np.abs(cov).max():
        return False
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return False
    return True
