"""RANSAC plane fit whose result depends only on the points and the seed.

Open3D's `PointCloud.segment_plane` (0.20) runs its iterations on OpenMP threads that shrink the
iteration budget as soon as one of them finds a good plane, so with the same seed it returns a worse
plane when the threads are scheduled differently: measured on the 7-Scenes kitchen's gravity points,
2 of 4 processes run side by side on a loaded 2-core machine found a 1113-inlier plane instead of the
1129-inlier one, tilting the imported world by 0.29°, and the real-data tests of the kitchen failed now
and then. Here every hypothesis is drawn up front from a numpy generator and all are scored, in chunks.
"""

from __future__ import annotations

import numpy as np

_SCORE_POINTS = 4096  # every hypothesis is scored on this many of the points (all of them when fewer)
_FINALISTS = 16  # the best hypotheses there are scored again on all the points
_REFITS = 5  # least-squares refits of the winner to its inliers (until they stop changing)


def ransac_plane(
    points: np.ndarray, distance: float, iterations: int = 500, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The plane (a, b, c, d) with unit normal, a·x + b·y + c·z + d = 0, that most of `points` (N, 3) lie
    within `distance` of, refitted to its inliers by least squares until they stop changing, and the
    inliers' indices.

    Each of `iterations` hypotheses is the plane through 3 distinct points drawn by
    `np.random.default_rng(seed)`. As in preemptive RANSAC (Nistér 2003) all are scored on a random
    subset of _SCORE_POINTS points and the best _FINALISTS on all of them, so a large cloud costs
    `iterations` × 4096 distances, not × N. The most inliers win (ties: the smaller inlier RMS distance,
    then the earlier draw). Fewer than 3 points, or only degenerate triples: zeros, no inliers.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    none = (np.zeros(4), np.zeros(0, dtype=np.int64))
    if len(p) < 3:
        return none
    rng = np.random.default_rng(seed)
    triples = np.stack([rng.choice(len(p), 3, replace=False) for _ in range(iterations)])
    a, b, c = p[triples[:, 0]], p[triples[:, 1]], p[triples[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    valid = norms > 1e-12
    if not valid.any():
        return none
    normals = normals[valid] / norms[valid, None]
    offsets = -np.einsum("ij,ij->i", normals, a[valid])
    subset = p if len(p) <= _SCORE_POINTS else p[rng.choice(len(p), _SCORE_POINTS, replace=False)]
    finalists = _ranked(*_scores(subset, normals, offsets, distance))[:_FINALISTS]
    best = finalists[_ranked(*_scores(p, normals[finalists], offsets[finalists], distance))[0]]
    plane = np.r_[normals[best], offsets[best]]
    inliers = np.flatnonzero(np.abs(p @ plane[:3] + plane[3]) <= distance)
    for _ in range(_REFITS):
        if len(inliers) < 3:
            break
        refit = _least_squares_plane(p[inliers])
        refit = refit if refit[:3] @ plane[:3] >= 0 else -refit  # keep the hypothesis' orientation
        plane, before = refit, inliers
        inliers = np.flatnonzero(np.abs(p @ plane[:3] + plane[3]) <= distance)
        if np.array_equal(inliers, before):
            break
    return plane, inliers


def _scores(
    points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per plane hypothesis: its inlier count among points, and their RMS distance."""
    dist = np.abs(points @ normals.T + offsets)  # (N, hypotheses)
    inside = dist <= distance
    counts = inside.sum(axis=0)
    rms = np.sqrt((np.where(inside, dist, 0.0) ** 2).sum(axis=0) / np.maximum(counts, 1))
    return counts, rms


def _ranked(counts: np.ndarray, rms: np.ndarray) -> np.ndarray:
    """Hypothesis indices, best first: most inliers, then smallest RMS distance, then earliest."""
    return np.lexsort((np.arange(len(counts)), rms, -counts))


def _least_squares_plane(points: np.ndarray) -> np.ndarray:
    """The total-least-squares plane of points: normal along the covariance's smallest eigenvector."""
    centre = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - centre).T))
    n = vectors[:, 0]
    return np.r_[n, -n @ centre]
