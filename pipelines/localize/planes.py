"""A plane id for every map point: the floor plan's walls where `semmap floorplan` ran, then planar
patches segmented from the remaining points (RANSAC plane of core/plane_ransac.py, split into connected
patches by Open3D's DBSCAN).

CoplaMatch fits one homography per plane and keyframe, so a plane here is a set of map points that lie
on one physical plane: coplanarity matters, not extent, but RANSAC planes through clutter are split into
connected patches so that one plane is one surface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import pyarrow as pa

from pipelines.core.plane_ransac import ransac_plane


@dataclass
class Plane:
    """n·x = d (world frame); `source` floorplan (with its `wall` id) or segmented."""

    normal: np.ndarray
    d: float
    source: str
    wall: int | None
    points: int


def wall_planes(
    xyz: np.ndarray, walls: pa.Table, distance_m: float, margin_m: float
) -> tuple[np.ndarray, list[Plane]]:
    """Points within `distance_m` of a wall's observed face and within `margin_m` of its extent."""
    label = np.full(len(xyz), -1, np.int32)
    best = np.full(len(xyz), np.inf)
    planes: list[Plane] = []
    cols = walls.to_pydict()
    for i in range(walls.num_rows):
        n = np.asarray(cols["normal"][i], float)
        d = float(cols["pps"][i][2])
        a, b = np.asarray(cols["start"][i], float), np.asarray(cols["end"][i], float)
        along = b - a
        length = float(np.linalg.norm(along))
        if length < 1e-6:
            continue
        s = (xyz[:, :2] - a) @ (along / length)
        dist = np.abs(xyz @ n - d)
        sel = (
            (dist < distance_m)
            & (dist < best)
            & (s > -margin_m)
            & (s < length + margin_m)
            & (xyz[:, 2] > cols["z_min"][i] - margin_m)
            & (xyz[:, 2] < cols["z_max"][i] + margin_m)
        )
        if not sel.any():
            continue
        label[sel], best[sel] = len(planes), dist[sel]
        planes.append(Plane(n, d, "floorplan", int(cols["wall"][i]), 0))
    return _count(label, planes)


def segment_planes(
    xyz: np.ndarray,
    label: np.ndarray,
    planes: list[Plane],
    distance_m: float,
    max_planes: int,
    min_points: int,
    cluster_m: float,
    seed: int = 0,
) -> tuple[np.ndarray, list[Plane]]:
    """Add planes segmented from the points still without one (label −1), largest first."""
    label = label.copy()
    free = np.flatnonzero(label < 0)
    tries = 0
    while (
        len(free) >= min_points
        and tries < 2 * max_planes
        and len([p for p in planes if p.source == "segmented"]) < max_planes
    ):
        tries += 1
        model, inl = ransac_plane(xyz[free], distance_m, iterations=500, seed=seed + tries)
        if len(inl) < min_points:
            break
        n = np.asarray(model[:3], float)
        scale = float(np.linalg.norm(n))
        n, d = n / scale, -float(model[3]) / scale
        inlier_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz[free[inl]]))
        patches = np.asarray(inlier_cloud.cluster_dbscan(cluster_m, 5), int)
        taken = np.zeros(len(free), bool)
        taken[inl] = True  # even small patches leave the pool, so RANSAC moves on to other planes
        for c in np.unique(patches[patches >= 0]):
            members = free[inl[patches == c]]
            if len(members) >= min_points:
                label[members] = len(planes)
                planes.append(Plane(n, d, "segmented", None, 0))
        free = free[~taken]
    return _count(label, planes)


def _count(label: np.ndarray, planes: list[Plane]) -> tuple[np.ndarray, list[Plane]]:
    counts = np.bincount(label[label >= 0], minlength=len(planes))
    for p, c in zip(planes, counts, strict=True):
        p.points = int(c)
    return label, planes
