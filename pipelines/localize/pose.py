"""Absolute camera pose from 2D–3D correspondences: pycolmap's LO-RANSAC P3P with non-linear refinement
(`estimate_and_refine_absolute_pose`). pycolmap works in cam_from_world; T_world_cam is returned."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.colmap import cam_from_world, colmap_camera, world_cam
from pipelines.core.pycolmap_safe import pycolmap
from pipelines.core.se3 import invert_T


@dataclass
class PoseEstimate:
    T_world_cam: np.ndarray
    inliers: np.ndarray  # (M,) bool over the correspondences


def estimate_pose(
    xy: np.ndarray, xyz: np.ndarray, camera: PinholeCamera, max_error_px: float, seed: int = 0
) -> PoseEstimate | None:
    """RANSAC + refinement of the pose of `camera` seeing world points xyz at pixels xy; None if it fails."""
    if len(xy) < 4:
        return None
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.max_error = max_error_px
    options.ransac.random_seed = seed
    result = pycolmap.estimate_and_refine_absolute_pose(
        np.ascontiguousarray(xy, np.float64),
        np.ascontiguousarray(xyz, np.float64),
        colmap_camera(camera),
        options,
    )
    if result is None:
        return None
    return PoseEstimate(world_cam(result["cam_from_world"]), np.asarray(result["inlier_mask"], bool))


def reprojection_error(
    T_world_cam: np.ndarray, camera: PinholeCamera, xy: np.ndarray, xyz: np.ndarray
) -> np.ndarray:
    """Pixel distance between xy and the projections of xyz (inf behind the camera)."""
    T = invert_T(T_world_cam)
    pc = xyz @ T[:3, :3].T + T[:3, 3]
    uv, z = camera.project(pc)
    err = np.linalg.norm(uv - xy, axis=1)
    return np.where(z > 1e-6, err, np.inf)


def unique_count(query: np.ndarray, mask: np.ndarray) -> int:
    """Distinct query keypoints among the rows in `mask` (a keypoint matched twice counts once)."""
    return len(np.unique(query[mask]))


def select_pose(
    xy: np.ndarray,
    xyz: np.ndarray,
    query: np.ndarray,
    planes: list[np.ndarray],
    seed: np.ndarray,
    camera: PinholeCamera,
    max_error_px: float,
    min_rows: int,
) -> tuple[PoseEstimate | None, int]:
    """Hypothesize and verify at the level of correspondence groups: the seeds (pycolmap's LO-RANSAC,
    what the ratio matcher alone would give) and each plane hypothesis (a quick OpenCV RANSAC P3P),
    scored by the distinct seed keypoints each pose explains, then by all keypoints it explains; the
    winner is re-estimated (pycolmap) from every correspondence it explains. A wrong homography yields
    many mutually consistent correspondences, but few descriptor-backed seeds agree with it. Returns
    the pose (inliers over all rows) and its seed support."""
    best, best_T, best_score = None, None, (-1, -1)
    for i, sel in enumerate([seed, *planes]):
        if sel.sum() < min_rows:
            continue
        if i == 0:
            est = estimate_pose(xy[sel], xyz[sel], camera, max_error_px)
            T = None if est is None else est.T_world_cam
        else:
            T = quick_pose(xy[sel], xyz[sel], camera, max_error_px)
        if T is None:
            continue
        ok = reprojection_error(T, camera, xy, xyz) < max_error_px
        score = (unique_count(query, ok & seed), unique_count(query, ok))
        if score > best_score:
            best, best_T, best_score = ok, T, score
    if best is None:
        return None, 0
    T = refine_pose(best_T, xy[best], xyz[best], camera)
    ok = reprojection_error(T, camera, xy, xyz) < max_error_px
    return PoseEstimate(T, ok), unique_count(query, ok & seed)


def refine_pose(
    T_world_cam: np.ndarray, xy: np.ndarray, xyz: np.ndarray, camera: PinholeCamera
) -> np.ndarray:
    """pycolmap's non-linear refinement (robust Cauchy loss) of a pose from correspondences already
    known to agree with it; the pose itself if the refinement fails."""
    result = pycolmap.refine_absolute_pose(
        cam_from_world(T_world_cam),
        np.ascontiguousarray(xy, np.float64),
        np.ascontiguousarray(xyz, np.float64),
        np.ones(len(xy), bool),
        colmap_camera(camera),
    )
    return T_world_cam if result is None else world_cam(result["cam_from_world"])


def quick_pose(
    xy: np.ndarray, xyz: np.ndarray, camera: PinholeCamera, max_error_px: float, iterations: int = 100
) -> np.ndarray | None:
    """A fast pose hypothesis (OpenCV RANSAC AP3P, no refinement): T_world_cam, or None."""
    if len(xy) < 4:
        return None
    ok, rvec, tvec, _ = cv2.solvePnPRansac(
        xyz.astype(np.float64), xy.astype(np.float64), camera.K, None, iterationsCount=iterations,
        reprojectionError=max_error_px, confidence=0.99, flags=cv2.SOLVEPNP_AP3P,
    )  # fmt: skip
    if not ok:
        return None
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return invert_T(T)
