"""2D–3D matchers between a query's keypoints and the map points of its retrieved keyframes.

All three share one similarity matrix S = Dq · Dmᵀ (unit descriptors, features.unit), computed once
(`Similarity`).
- `nn`: mutual nearest neighbours within each keyframe.
- `ratio`: mutual nearest neighbours that also pass Lowe's ratio test on descriptor distance
  (√(2 − 2s)) within each keyframe.
- `coplamatch` (Matez-Bandera et al., Sensors 2025): for each retrieved keyframe and each map plane in
  it, tentative matches (each plane point's best query keypoints by descriptor, no ratio test) give a
  robust homography keyframe → query; the homography then decides the correspondences: every plane
  point is mapped into the query and takes the query keypoint within a few pixels of it, descriptor
  similarity only breaking ties (and a weak floor); the homography is refitted on those and the guided
  step repeated once. Keypoints of different detectors sit a few pixels apart on the same physical
  points, so geometry finds them where descriptors alone do not. The union over planes is returned,
  and the hypotheses' RANSAC inliers as descriptor-backed `seeds` (for the pose check of the query).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from pipelines.core.homography import apply_homography


@dataclass
class Candidates:
    """Map points of the retrieved keyframes: global point index, keyframe, plane, keyframe pixel and
    unit descriptor."""

    point: np.ndarray
    keyframe: np.ndarray
    plane: np.ndarray
    xy: np.ndarray
    desc: np.ndarray


@dataclass
class Matches:
    """Correspondences query keypoint → candidate (column of S); `seed`: the ratio-test ones."""

    query: np.ndarray
    cand: np.ndarray
    seed: np.ndarray
    hypotheses: int = 0
    group: np.ndarray | None = None  # CoplaMatch: the plane hypothesis of each row, −1 for seeds only

    @classmethod
    def empty(cls) -> Matches:
        z = np.zeros(0, int)
        return cls(z, z, np.zeros(0, bool))


def _blocks(keyframe: np.ndarray) -> list[np.ndarray]:
    """Column indices of each keyframe's candidates (contiguous: candidates are grouped by keyframe)."""
    change = np.flatnonzero(np.diff(keyframe)) + 1
    edges = np.concatenate([[0], change, [len(keyframe)]])
    return [np.arange(a, b) for a, b in itertools.pairwise(edges) if b > a]


class Similarity:
    """The similarity matrix S (queries × candidates) and, computed once when needed, its transpose as
    a C-ordered copy: numpy reduces along contiguous rows fast and along columns slowly."""

    def __init__(self, S: np.ndarray):
        self.S = S
        self._T: np.ndarray | None = None

    @property
    def T(self) -> np.ndarray:
        if self._T is None:
            self._T = np.ascontiguousarray(self.S.T)
        return self._T


def _mutual_best(sim: Similarity, cols: np.ndarray, ratio: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Mutual nearest neighbours of query rows and `cols`, optionally with Lowe's ratio test."""
    a, b = cols[0], cols[-1] + 1  # contiguous
    sub = sim.S[:, a:b]
    best = sub.argmax(axis=1)
    rows = np.arange(len(sub))
    s1 = sub[rows, best]
    mutual = sim.T[a:b].argmax(axis=1)[best] == rows
    if ratio is not None and sub.shape[1] > 1:
        s2 = _second_best(sub, rows, best)
        d1 = np.sqrt(np.maximum(2 - 2 * s1, 0))
        d2 = np.sqrt(np.maximum(2 - 2 * s2, 0))
        mutual &= d1 < ratio * d2
    q = np.flatnonzero(mutual)
    return q, cols[best[q]]


def match_nn(sim: Similarity, cand: Candidates, ratio: float | None = None) -> Matches:
    """Mutual nearest neighbours per keyframe (with `ratio`: and Lowe's test); all are seeds."""
    pairs = [_mutual_best(sim, cols, ratio) for cols in _blocks(cand.keyframe)]
    if not pairs:
        return Matches.empty()
    q = np.concatenate([p[0] for p in pairs])
    c = np.concatenate([p[1] for p in pairs])
    return Matches(q, c, np.ones(len(q), bool))


def match_coplamatch(
    sim: Similarity, q_xy: np.ndarray, cand: Candidates, config: dict, q_region: np.ndarray | None = None
) -> Matches:
    """CoplaMatch (see the module docstring); parameters are the query config's CoplaMatch keys.

    `q_region`: a query plane per keypoint (−1 none) when the query's depth segmented them; each map
    plane is then paired with each query plane its points' most similar keypoints fall in, and seeds,
    homography and guided matches stay inside that query plane. Without it every plane hypothesis
    claims its own query region (multi-homography segmentation). Returns the union of every
    hypothesis's guided correspondences (`group` = hypothesis id) and the strict ratio matches (`seed`,
    group −1 unless a hypothesis also found them)."""
    strict = match_nn(sim, cand, config["ratio"])
    if len(q_xy) < 4:
        return strict
    S = sim.S
    best, passes = _column_seeds(sim.T, config["seed_ratio"])
    regions = _query_regions(q_xy, q_region, config["homography_min_inliers"])
    out_q, out_c, out_g = [strict.query], [strict.cand], [np.full(len(strict.query), -1)]
    hypotheses = 0
    groups = cand.keyframe.astype(np.int64) * (int(cand.plane.max()) + 2) + cand.plane
    ids, counts = np.unique(groups[cand.plane >= 0], return_counts=True)
    label = None if q_region is None else np.asarray(q_region)
    for g in ids[counts >= config["plane_min_points"]]:
        cols = np.flatnonzero(groups == g)
        # a map plane is paired with a query plane only where enough of its points' most similar
        # keypoints fall in it
        hits = None if label is None else np.bincount(label[best[cols]] + 1, minlength=int(label.max()) + 2)
        for region in regions:
            if region.rows is not None and hits[region.label + 1] < config["homography_min_inliers"]:
                continue
            H = _plane_hypothesis(
                *region.seeds(sim.T, cols, best, passes, config), q_xy, cand.xy[cols], config
            )
            if H is None:
                continue
            q, c = _guided(S, region, cand.xy[cols], cols, H, config)
            if len(q) >= config["homography_min_inliers"]:  # refit on the guided correspondences, guide again
                H2, mask = cv2.findHomography(cand.xy[c], q_xy[q], cv2.RANSAC, config["homography_error_px"])
                H2 = (
                    None
                    if H2 is None or mask.sum() < config["homography_min_inliers"]
                    else _plausible(H2, cand.xy[cols])
                )
                if H2 is not None:
                    q, c = _guided(S, region, cand.xy[cols], cols, H2, config)
            if len(q) < config["homography_min_inliers"]:
                continue
            out_q.append(q)
            out_c.append(c)
            out_g.append(np.full(len(q), hypotheses))
            hypotheses += 1
    q, c, grp = np.concatenate(out_q), np.concatenate(out_c), np.concatenate(out_g)
    seed = np.zeros(len(q), bool)
    seed[: len(strict.query)] = True
    # one row per (query keypoint, candidate): the first hypothesis that found it, seed if any was a seed
    key = q.astype(np.int64) * len(cand.point) + c
    uniq, inverse = np.unique(key, return_inverse=True)
    is_seed = np.zeros(len(uniq), bool)
    np.logical_or.at(is_seed, inverse, seed)
    group = np.full(len(uniq), -1)
    order = np.flatnonzero(grp >= 0)[::-1]  # the earliest hypothesis wins: written last
    group[inverse[order]] = grp[order]
    return Matches(uniq // len(cand.point), uniq % len(cand.point), is_seed, hypotheses, group)


@dataclass
class _Region:
    """Query keypoints a plane hypothesis may use: `rows` (None: all of them) and a KD-tree over their
    pixels."""

    rows: np.ndarray | None
    tree: cKDTree
    label: int = -1  # the query plane's id in q_region

    def seeds(
        self, ST: np.ndarray, cols: np.ndarray, best: np.ndarray, passes: np.ndarray, config: dict
    ) -> tuple[np.ndarray, np.ndarray]:
        """Tentative matches of the plane points `cols` inside the region: each point's most similar
        region keypoint and whether it passes the relaxed ratio test among the region's keypoints (the
        precomputed global ones for the whole query)."""
        if self.rows is None:
            return best[cols], passes[cols]
        local, ok = _column_seeds(ST[cols][:, self.rows], config["seed_ratio"])
        return self.rows[local], ok


def _query_regions(q_xy: np.ndarray, q_region: np.ndarray | None, min_points: int) -> list[_Region]:
    """One region per query plane with at least `min_points` keypoints, then the whole query."""
    out = [_Region(None, cKDTree(q_xy))]
    if q_region is None:
        return out
    for r in np.unique(q_region[q_region >= 0]):
        rows = np.flatnonzero(q_region == r)
        if len(rows) >= min_points:
            out.append(_Region(rows, cKDTree(q_xy[rows]), int(r)))
    return out


def _second_best(M: np.ndarray, rows: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Each row's second-largest value, given its argmax `best`: the best entries are masked in place
    and restored (no copy of a matrix this large)."""
    s1 = M[rows, best]
    M[rows, best] = -np.inf
    try:
        return M.max(axis=1)
    finally:
        M[rows, best] = s1


def _column_seeds(ST: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Each candidate's most similar query keypoint (ST: candidates × queries), and whether it passes
    the (relaxed) ratio test."""
    rows = np.arange(ST.shape[0])
    best = ST.argmax(axis=1)
    s1 = ST[rows, best]
    if ST.shape[1] < 2:
        return best, np.ones(len(rows), bool)
    s2 = _second_best(ST, rows, best)
    return best, np.sqrt(np.maximum(2 - 2 * s1, 0)) < ratio * np.sqrt(np.maximum(2 - 2 * s2, 0))


def _plane_hypothesis(
    best: np.ndarray, passes: np.ndarray, q_xy: np.ndarray, kf_xy: np.ndarray, config: dict
) -> np.ndarray | None:
    """A robust homography keyframe → query from tentative matches of the plane's points (each point's
    most similar query keypoint, kept when it passes the relaxed ratio `seed_ratio`); None when fewer
    than `homography_min_inliers` distinct query keypoints support it or it is implausible."""
    keep = np.flatnonzero(passes)
    if len(np.unique(best[keep])) < config["homography_min_inliers"]:
        return None
    H, mask = cv2.findHomography(
        kf_xy[keep].astype(np.float32), q_xy[best[keep]].astype(np.float32), cv2.USAC_MAGSAC,
        config["homography_error_px"], maxIters=int(config["homography_iters"]), confidence=0.999,
    )  # fmt: skip
    if H is None or mask is None:
        return None
    inl = mask.ravel().astype(bool)
    if len(np.unique(best[keep][inl])) < config["homography_min_inliers"]:
        return None
    return _plausible(H, kf_xy)


def _plausible(H: np.ndarray, kf_xy: np.ndarray) -> np.ndarray | None:
    """H scaled so that the plane points' centroid maps in front (w > 0), if it preserves orientation
    there with a local area change within 1/64..64; else None."""
    c = kf_xy.mean(axis=0)
    h = H @ np.array([c[0], c[1], 1.0])
    if abs(h[2]) < 1e-12:
        return None
    if h[2] < 0:
        H, h = -H, -h
    J = (H[:2, :2] * h[2] - np.outer(h[:2], H[2, :2])) / h[2] ** 2
    det = float(np.linalg.det(J))
    return H if 1 / 64 < det < 64 else None


def _guided(
    S: np.ndarray,
    region: _Region,
    kf_xy: np.ndarray,
    cols: np.ndarray,
    H: np.ndarray,
    config: dict,
) -> tuple[np.ndarray, np.ndarray]:
    """Each plane point mapped by H takes the most similar region keypoint within the radius (above the
    weak similarity floor); each query keypoint keeps its most similar plane point."""
    proj = apply_homography(H, kf_xy)
    ok = np.all(np.isfinite(proj), axis=1)
    empty = np.zeros(0, int)
    if not ok.any():
        return empty, empty
    dist, nbr = region.tree.query(proj[ok], k=4, distance_upper_bound=config["guided_radius_px"])
    local = np.flatnonzero(ok)
    valid = np.isfinite(dist)
    nbr_safe = np.where(valid, nbr, 0)
    if region.rows is not None:
        nbr_safe = region.rows[nbr_safe]
    sim = np.where(valid, S[nbr_safe, cols[local][:, None]], -np.inf)
    pick = sim.argmax(axis=1)
    best_sim = sim[np.arange(len(local)), pick]
    good = best_sim >= config["guided_min_similarity"]
    q = nbr_safe[np.arange(len(local)), pick][good]
    c = cols[local[good]]
    s = best_sim[good]
    order = np.lexsort((-s, q))
    first = np.ones(len(order), bool)
    first[1:] = q[order][1:] != q[order][:-1]
    return q[order][first], c[order][first]
