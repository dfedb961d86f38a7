"""Wall thickness from the two antiparallel faces of a wall (issue item 5).

Two faces are paired when their normals are opposite within `parallel_tol_deg`, they overlap along the
wall, and the wall between them, t = (d_A − n_A·c) + (d_B − n_B·c) at a point c of the overlap, is
consistent with [`thickness_min_m`, `thickness_max_m`] within 3σ; its variance σ² is propagated from both
faces' PPS covariances (pipelines.core.plane_space.pps_depth_behind), and σ must be smaller than the
prior's (below): a pair of faces placed no surer than that measures nothing. The estimate is the posterior of
the thickness under a uniform prior on that interval, N(t, σ²) truncated to it (a 2 cm measurement of a
wall known to be at least 4 cm thick says "about 4 cm", it is not thrown away): its median, the estimate
of least expected absolute error (the mean would push thin walls measured with a large σ thicker), and
its standard deviation. Each pair keeps the stretch of wall where the faces overlap: a wall piece takes
the pairs over it (weighted by overlap and inverse variance), so a long face opposite two walls of
different thickness gives each its own; the face as a whole averages its pairs by inverse variance (its
centreline). An unpaired face keeps the default thickness, flagged unobserved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import truncnorm

from pipelines.core.plane_space import azimuth_difference, pps_depth_behind
from pipelines.floorplan.fusion import WallFace

MIN_OVERLAP_M = 0.3
PAIR_SIGMAS = 3.0  # a measured thickness this many σ outside [min, max] does not pair


@dataclass(frozen=True)
class PairThickness:
    """One two-face measurement: thickness (m), its variance, and the overlap's ends in world xy (2, 2)."""

    value: float
    var: float
    ends: np.ndarray


@dataclass
class Thickness:
    """A face's wall thickness (m), its standard deviation, whether two faces measured it, and the pairs."""

    value: float
    std: float
    observed: bool
    pairs: tuple[PairThickness, ...] = ()


def thickness_prior_sigma(config: dict) -> float:
    """Std of the uniform thickness prior on [`thickness_min_m`, `thickness_max_m`]: what is known of a
    wall's thickness before two faces measure it."""
    return (config["thickness_max_m"] - config["thickness_min_m"]) / np.sqrt(12.0)


def pair_thickness(a: WallFace, b: WallFace, config: dict) -> PairThickness | None:
    """The thickness of the wall whose faces are a and b over their overlap, or None when they do not pair."""
    if abs(azimuth_difference(a.mean[1], b.mean[1] + np.pi)) > np.radians(config["parallel_tol_deg"]):
        return None
    ends_b = b.anchor + np.outer(b.s_range, b.direction)
    sb = np.sort(a.along(ends_b))
    lo, hi = max(a.s_range[0], sb[0]), min(a.s_range[1], sb[1])
    if hi - lo < MIN_OVERLAP_M:
        return None
    n_a = a.normal
    xy = a.anchor + 0.5 * (lo + hi) * a.direction
    z = 0.5 * (max(a.z_range[0], b.z_range[0]) + min(a.z_range[1], b.z_range[1]))
    c = np.array([*xy, z])
    c -= n_a * (c @ n_a - a.mean[2])  # onto face a
    ta, va = pps_depth_behind(a.mean, a.cov, c)
    tb, vb = pps_depth_behind(b.mean, b.cov, c)
    t, sd = ta + tb, float(np.sqrt(va + vb))
    lo_t, hi_t = config["thickness_min_m"], config["thickness_max_m"]
    if sd >= thickness_prior_sigma(config):  # no surer than the uniform prior: it measures nothing
        return None
    if not lo_t - PAIR_SIGMAS * sd <= t <= hi_t + PAIR_SIGMAS * sd:
        return None
    post = truncnorm((lo_t - t) / sd, (hi_t - t) / sd, loc=t, scale=sd)
    return PairThickness(float(post.median()), float(post.var()), a.anchor + np.outer([lo, hi], a.direction))


def face_thickness(faces: list[WallFace], config: dict) -> dict[int, Thickness]:
    """Thickness of every face (see the module docstring); O(F²) over the final faces only."""
    pairs: dict[int, list[PairThickness]] = {f.id: [] for f in faces}
    for i, a in enumerate(faces):
        for b in faces[i + 1 :]:
            p = pair_thickness(a, b, config)
            if p is not None:
                pairs[a.id].append(p)
                pairs[b.id].append(p)
    out = {}
    for fid, ps in pairs.items():
        if not ps:
            out[fid] = Thickness(config["default_thickness_m"], float("nan"), False)
            continue
        value, std = weighted_thickness(ps, np.ones(len(ps)))
        out[fid] = Thickness(value, std, True, tuple(ps))
    return out


def weighted_thickness(pairs: list[PairThickness], share: np.ndarray) -> tuple[float, float]:
    """Mean of the pairs weighted by share / variance, and its standard deviation (independent pairs)."""
    var = np.array([max(p.var, 1e-12) for p in pairs])
    w = np.asarray(share, float) / var
    value = float(w @ np.array([p.value for p in pairs]) / w.sum())
    return value, float(np.sqrt(w**2 @ var) / w.sum())
