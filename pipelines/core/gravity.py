"""Estimating the world's up direction when a dataset has no gravity vector.

Prior: cameras are carried upright, so the mean of the cameras' −y axes (OpenCV: y points down)
approximates up. Refinement: the dominant plane among points whose normals lie near that prior
(floor, tables, ceiling are all horizontal) gives the precise direction.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from pipelines.core.plane_ransac import ransac_plane
from pipelines.core.se3 import rotation_between

UP = np.array([0.0, 0.0, 1.0])


def up_prior_from_cameras(rotations_world_cam: np.ndarray) -> np.ndarray:
    """Mean up direction (−y of each camera) in the world frame, unit length."""
    up = -np.asarray(rotations_world_cam)[:, :, 1].sum(axis=0)
    n = np.linalg.norm(up)
    return up / n if n > 0 else UP.copy()


def up_from_horizontal_planes(
    points: np.ndarray,
    prior_up: np.ndarray,
    *,
    max_angle_deg: float = 30.0,
    voxel: float = 0.05,
    distance: float = 0.02,
    seed: int = 0,
) -> np.ndarray | None:
    """Normal of the dominant horizontal plane (sign towards prior_up), or None if none is found."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=float)))
    pcd = pcd.voxel_down_sample(voxel)
    if len(pcd.points) < 100:
        return None
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * voxel, max_nn=30))
    normals = np.asarray(pcd.normals)
    near = np.abs(normals @ prior_up) > np.cos(np.radians(max_angle_deg))
    if near.sum() < 100:
        return None
    cand = np.asarray(pcd.points)[near]
    plane, inliers = ransac_plane(cand, distance, iterations=500, seed=seed)  # not Open3D's: see its module
    if len(inliers) < 50:
        return None
    n = np.asarray(plane[:3], dtype=float)
    n /= np.linalg.norm(n)
    return n if n @ prior_up >= 0 else -n


def alignment_to_z_up(up: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R @ up = +z (applied on the left of every T_world_cam)."""
    return rotation_between(up, UP)
