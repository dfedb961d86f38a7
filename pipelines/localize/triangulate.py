"""Map points of a scan without depth: keypoints matched between keyframes that look at the same place,
chained into tracks and triangulated through pycolmap with the scan's poses held fixed.

1. Pairs: each keyframe with its `triangulate_neighbours` keyframes whose optical axes differ by at most
   `triangulate_view_angle_deg`, nearest by the distance between the points `triangulate_look_at_m`
   ahead of either camera (pose only: the same place seen, whether by moving or by turning).
2. Matches: mutual nearest neighbours of the unit descriptors (`features.unit`) with Lowe's ratio test
   (`matchers.match_nn`), kept when their Sampson distance to the epipolar geometry of the two known
   poses is within `triangulate_epipolar_px`.
3. Tracks: the connected components of the match graph over all keyframe keypoints (union-find); a
   track holding two keypoints of one keyframe is contradictory and dropped.
4. Points: `pycolmap.estimate_triangulation` per track (LO-RANSAC over its observations, reprojection
   residual, inliers within `triangulate_max_error_px`, sample angle ≥ `triangulate_min_angle_deg`).
   A point is kept when ≥ 2 observations are inliers, its widest pair of inlier rays spans at least
   the minimum angle, and its depth is within min_depth_m…max_depth_m in every inlier keyframe.

The map keeps its layout (a map point is one keyframe keypoint with a world position): a track yields
one map point per inlier keyframe, all at the track's position.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from pipelines.core.camera import PinholeCamera
from pipelines.core.colmap import cam_from_world, colmap_camera
from pipelines.core.pycolmap_safe import pycolmap
from pipelines.core.se3 import invert_T
from pipelines.localize.matchers import Candidates, Similarity, match_nn


@dataclass
class Triangulated:
    """Per keyframe: the indices of its keypoints that became map points and their (M_k, 3) world
    positions; `counts` says how many pairs, matches and tracks led there."""

    keep: list[np.ndarray]
    xyz: list[np.ndarray]
    counts: dict[str, int | float] = field(default_factory=dict)


def neighbour_pairs(
    T_world_cam: np.ndarray, neighbours: int, max_view_angle_deg: float, look_at_m: float
) -> np.ndarray:
    """(P, 2) keyframe pairs i < j: each keyframe with its `neighbours` nearest by look-at point among
    those whose optical axes are within `max_view_angle_deg` of its own."""
    axis = T_world_cam[:, :3, 2]
    look = T_world_cam[:, :3, 3] + look_at_m * axis
    dist = np.linalg.norm(look[:, None] - look[None], axis=2)
    dist[axis @ axis.T < np.cos(np.radians(max_view_angle_deg))] = np.inf
    np.fill_diagonal(dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :neighbours]
    i = np.repeat(np.arange(len(dist)), order.shape[1])
    j = order.ravel()
    ok = np.isfinite(dist[i, j])
    pairs = np.sort(np.stack([i[ok], j[ok]], axis=1), axis=1)
    return np.unique(pairs, axis=0).reshape(-1, 2)


def fundamental(K: np.ndarray, T_world_a: np.ndarray, T_world_b: np.ndarray) -> np.ndarray:
    """F with x_bᵀ F x_a = 0 for pixels of one camera K at the two poses."""
    T_b_a = invert_T(T_world_b) @ T_world_a
    K_inv = np.linalg.inv(K)
    return K_inv.T @ pycolmap.essential_matrix_from_pose(pycolmap.Rigid3d(T_b_a[:3])) @ K_inv


def sampson_px(F: np.ndarray, xy_a: np.ndarray, xy_b: np.ndarray) -> np.ndarray:
    """Sampson distance (px) of corresponding pixel rows to the epipolar geometry F."""
    a = np.column_stack([xy_a, np.ones(len(xy_a))])
    b = np.column_stack([xy_b, np.ones(len(xy_b))])
    Fa, Fb = a @ F.T, b @ F
    num = np.einsum("ij,ij->i", b, Fa)
    den = Fa[:, 0] ** 2 + Fa[:, 1] ** 2 + Fb[:, 0] ** 2 + Fb[:, 1] ** 2
    return np.abs(num) / np.sqrt(np.maximum(den, 1e-300))


def match_pair(
    desc_a: np.ndarray, desc_b: np.ndarray, xy_a: np.ndarray, xy_b: np.ndarray, F: np.ndarray, config: dict
) -> tuple[np.ndarray, np.ndarray]:
    """Keypoint indices (in a, in b) of the ratio-test mutual nearest neighbours of unit descriptors
    that agree with the epipolar geometry F."""
    if len(desc_a) == 0 or len(desc_b) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    n = len(desc_b)
    cand = Candidates(np.arange(n), np.zeros(n, np.int32), np.full(n, -1, np.int32), xy_b, desc_b)
    m = match_nn(Similarity(desc_a @ desc_b.T), cand, config["triangulate_ratio"])
    ok = sampson_px(F, xy_a[m.query].astype(float), xy_b[m.cand].astype(float))
    ok = ok <= config["triangulate_epipolar_px"]
    return m.query[ok], m.cand[ok]


def build_tracks(
    start: np.ndarray, matches: list[tuple[int, int, np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tracks from pairwise matches between keyframes whose keypoints are numbered from `start[k]` on
    (`start[-1]` of them in all): the keypoint number and keyframe of every observation, sorted by
    track, and each track's first row (plus the row count at the end). Tracks with two keypoints of one
    keyframe are dropped."""
    a = np.concatenate([start[i] + ia for i, _, ia, _ in matches] + [np.zeros(0, int)])
    b = np.concatenate([start[j] + ib for _, j, _, ib in matches] + [np.zeros(0, int)])
    n, kfs = int(start[-1]), len(start) - 1
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    node = np.unique(np.concatenate([a, b]))
    label = label[node]
    keyframe = np.searchsorted(start, node, side="right") - 1
    size = np.bincount(label)
    distinct = np.bincount(np.unique(label * kfs + keyframe) // kfs, minlength=len(size))
    ok = distinct[label] == size[label]
    order = np.argsort(label[ok], kind="stable")
    node, label, keyframe = node[ok][order], label[ok][order], keyframe[ok][order]
    first = np.flatnonzero(np.r_[True, label[1:] != label[:-1]]) if len(label) else np.zeros(0, int)
    return node, keyframe, np.append(first, len(label))


def triangulate(
    camera: PinholeCamera,
    T_world_cam: np.ndarray,
    keypoints_xy: list[np.ndarray],
    unit_desc: list[np.ndarray],
    config: dict,
) -> Triangulated:
    """Map points of keyframes with known poses (K, 4, 4), keypoints and unit descriptors (module
    docstring); parameters are the build config's `triangulate_*` keys and depth range."""
    pairs = neighbour_pairs(
        T_world_cam,
        config["triangulate_neighbours"],
        config["triangulate_view_angle_deg"],
        config["triangulate_look_at_m"],
    )
    matches = []
    for i, j in pairs:
        F = fundamental(camera.K, T_world_cam[i], T_world_cam[j])
        ia, ib = match_pair(unit_desc[i], unit_desc[j], keypoints_xy[i], keypoints_xy[j], F, config)
        matches.append((int(i), int(j), ia, ib))
    start = np.concatenate([[0], np.cumsum([len(x) for x in keypoints_xy])]).astype(np.int64)
    node, kf, first = build_tracks(start, matches)
    xy = np.concatenate([*keypoints_xy, np.zeros((0, 2))]).astype(np.float64)[node]
    xyz, kept = _triangulate_tracks(camera, T_world_cam, xy, kf, first, config)
    keep, points = [], []
    for k in range(len(keypoints_xy)):
        rows = np.flatnonzero(kept & (kf == k))
        keep.append(node[rows] - start[k])
        points.append(xyz[rows])
    counts = {
        "keyframe_pairs": len(pairs),
        "pair_matches": int(sum(len(m[2]) for m in matches)),
        "tracks": len(first) - 1,
        "tracks_triangulated": int(np.unique(np.searchsorted(first, np.flatnonzero(kept), "right")).size),
    }
    return Triangulated(keep, points, counts)


def _triangulate_tracks(
    camera: PinholeCamera,
    T_world_cam: np.ndarray,
    xy: np.ndarray,
    kf: np.ndarray,
    first: np.ndarray,
    config: dict,
) -> tuple[np.ndarray, np.ndarray]:
    """Per observation row (pixel `xy` in keyframe `kf`, rows grouped by track from `first`): its
    track's world point, and whether the row is kept (a RANSAC inlier of a track that passes
    `_geometry_ok`)."""
    cam = colmap_camera(camera)
    poses = [cam_from_world(T) for T in T_world_cam]
    options = pycolmap.EstimateTriangulationOptions()
    options.residual_type = pycolmap.TriangulationResidualType.REPROJECTION_ERROR
    options.ransac.max_error = config["triangulate_max_error_px"]
    options.ransac.random_seed = 0
    options.min_tri_angle = np.radians(config["triangulate_min_angle_deg"])
    xyz = np.zeros((len(kf), 3))
    inlier = np.zeros(len(kf), bool)
    for a, b in itertools.pairwise(first.tolist()):
        result = pycolmap.estimate_triangulation(
            xy[a:b], [poses[k] for k in kf[a:b]], [cam] * (b - a), options
        )
        if result is not None:
            xyz[a:b] = result["xyz"]
            inlier[a:b] = result["inliers"]
    return xyz, inlier & _geometry_ok(T_world_cam, kf, xyz, inlier, first, config)


def _geometry_ok(
    T_world_cam: np.ndarray,
    kf: np.ndarray,
    xyz: np.ndarray,
    inlier: np.ndarray,
    first: np.ndarray,
    config: dict,
) -> np.ndarray:
    """Per row: its track's widest pair of inlier rays spans `triangulate_min_angle_deg`, it has ≥ 2
    inliers, and its point lies within min_depth_m…max_depth_m in every inlier keyframe."""
    length = np.diff(first)
    track = np.repeat(np.arange(len(length)), length)
    ray = xyz - T_world_cam[kf, :3, 3]
    depth = np.einsum("ni,ni->n", ray, T_world_cam[kf, :3, 2])  # z in the camera frame
    in_range = (depth >= config["min_depth_m"]) & (depth <= config["max_depth_m"])
    bad = np.bincount(track, inlier & ~in_range, minlength=len(length)) > 0
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-12)
    # every ordered pair of rows (r, s) within a track (tracks are short)
    reps = length[track]
    r = np.repeat(np.arange(len(kf)), reps)
    s = first[track][r] + np.arange(len(r)) - np.repeat(np.cumsum(reps) - reps, reps)
    pair = (r < s) & inlier[r] & inlier[s]
    min_cos = np.ones(len(length))
    np.minimum.at(min_cos, track[r[pair]], np.einsum("ij,ij->i", ray[r[pair]], ray[s[pair]]))
    wide = min_cos <= np.cos(np.radians(config["triangulate_min_angle_deg"]))
    two = np.bincount(track, inlier, minlength=len(length)) >= 2
    return (wide & two & ~bad)[track]
