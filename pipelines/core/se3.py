"""SE(3)/SO(3) helpers: exponential and logarithm maps, rigid-transform algebra, SO(3) projection.

Poses follow DESIGN.md: 4×4 `T_world_cam` (camera to world). Rotation perturbations are on the
left, in the world frame: R = Exp(δφ)·R̂.
"""

from __future__ import annotations

import numpy as np

_SMALL = 1e-10


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix [v]× with hat(a) @ b == cross(a, b); works on (..., 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def so3_exp(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix Exp(φ) of a rotation vector (axis × angle)."""
    from scipy.spatial.transform import Rotation  # scipy.spatial costs 0.3 s: not for `semmap validate`

    return Rotation.from_rotvec(np.asarray(phi, dtype=float)).as_matrix()


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector Log(R) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4×4 rigid transform from a rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (exact, no general matrix inverse)."""
    R, t = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ t)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4×4 rigid transform to (N, 3) points."""
    return points @ T[:3, :3].T + T[:3, 3]


def perturb_pose(T: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Apply a 6-vector [δt, δφ] in the DESIGN.md convention: t = t̂ + δt, R = Exp(δφ)·R̂."""
    return make_T(so3_exp(delta[3:]) @ T[:3, :3], T[:3, 3] + delta[:3])


def pose_difference(T: np.ndarray, T_ref: np.ndarray) -> np.ndarray:
    """The 6-vector [δt, δφ] with perturb_pose(T_ref, δ) == T (inverse of perturb_pose)."""
    return np.concatenate([T[:3, 3] - T_ref[:3, 3], so3_log(T[:3, :3] @ T_ref[:3, :3].T)])


def rotation_deviation(R: np.ndarray) -> float:
    """How far a 3×3 matrix is from a rotation: max |σᵢ − 1| of its singular values (0 for SO(3))."""
    s = np.linalg.svd(np.asarray(R, dtype=float), compute_uv=False)
    return float(np.max(np.abs(s - 1.0)))


def project_to_so3(R: np.ndarray) -> np.ndarray:
    """Closest rotation matrix (Frobenius norm) to a nearly orthonormal 3×3 matrix, via SVD."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def is_rigid(T: np.ndarray, tol: float = 1e-6) -> bool:
    """True for a finite 4×4 matrix whose rotation is orthonormal (within tol) with det +1."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol):
        return False
    R = T[:3, :3]
    return bool(np.abs(R.T @ R - np.eye(3)).max() <= tol and np.linalg.det(R) > 0)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking the direction a onto the direction b."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < _SMALL:
        if c > 0:
            return np.eye(3)
        # Opposite directions: rotate by π about any axis orthogonal to a.
        ortho = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(ortho) < 1e-6:
            ortho = np.cross(a, [0.0, 1.0, 0.0])
        return so3_exp(np.pi * ortho / np.linalg.norm(ortho))
    return so3_exp(axis / s * np.arctan2(s, c))


def perturb_poses(T: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Batched perturb_pose: (N, 4, 4) poses from one pose (4, 4) or N poses and N 6-vectors (N, 6)."""
    deltas = np.asarray(deltas, dtype=float).reshape(-1, 6)
    T = np.broadcast_to(np.asarray(T, dtype=float), (len(deltas), 4, 4))
    out = np.zeros((len(deltas), 4, 4))
    out[:, :3, :3] = so3_exp(deltas[:, 3:]) @ T[:, :3, :3]
    out[:, :3, 3] = T[:, :3, 3] + deltas[:, :3]
    out[:, 3, 3] = 1.0
    return out


def pose_differences(T: np.ndarray, T_ref: np.ndarray) -> np.ndarray:
    """Batched pose_difference: (N, 6) for poses and reference poses, each (4, 4) or (N, 4, 4)."""
    T, T_ref = np.broadcast_arrays(np.asarray(T, dtype=float), np.asarray(T_ref, dtype=float))
    T, T_ref = T.reshape(-1, 4, 4), T_ref.reshape(-1, 4, 4)
    dR = T[:, :3, :3] @ np.swapaxes(T_ref[:, :3, :3], -1, -2)
    return np.concatenate([T[:, :3, 3] - T_ref[:, :3, 3], so3_log(dR).reshape(-1, 3)], axis=1)


def camera_heading(R_world_cam: np.ndarray) -> float:
    """Azimuth (rad) of a camera's optical axis about the world's z (up) axis."""
    return float(np.arctan2(R_world_cam[1, 2], R_world_cam[0, 2]))


def level_rotation(R_world_cam: np.ndarray) -> np.ndarray:
    """R_level_cam: the camera's rotation with its heading taken out, Rz(−heading)·R. The level frame is
    gravity-aligned with x along the camera's heading, so directions in it do not depend on the world's
    yaw: the same view gives the same numbers (up to float64 rounding) however the world is turned."""
    heading = camera_heading(R_world_cam)
    c, s = np.cos(heading), np.sin(heading)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_world_cam
