"""Wall thickness from the two antiparallel faces of a wall (issue item 5).

Two faces are paired when their normals are opposite within `parallel_tol_deg`, they overlap along the
wall, and the wall between them, t = (d_A − n_A·c) + (d_B − n_B·c) at a point c of the overlap, is
consistent with [`thickness_min_m`, `thickness_max_m`] within 3σ; its variance σ² is propagated from both
faces' PPS covariances (pipelines.core.plane_space.pps_depth_behind). The estimate is the posterior of
the thickness under a uniform prior on that interval: the mean and standard deviation of N(t, σ²)
truncated to it (a 2 cm measurement of a wall known to be at least 4 cm thick says "about 4 cm", it is not
thrown away). A face paired more than once (a long face opposite two rooms) averages by inverse
variance; an unpaired face keeps the default thickness, flagged unobserved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import truncnorm

from pipelines.core.plane_space import azimuth_difference, pps_depth_behind
from pipelines.floorplan.fusion import WallFace

MIN_OVERLAP_M = 0.3
PAIR_SIGMAS = 3.0  # a measured thickness this many σ outside [min, max] does not pair


@dataclass
class Thickness:
    """A face's wall thickness (m), its standard deviation, and whether two faces measured it."""

    value: float
    std: float
    observed: bool


def pair_thickness(a: WallFace, b: WallFace, config: dict) -> tuple[float, float] | None:
    """(thickness, variance) of the wall whose faces are a and b, or None when they do not pair."""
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
    if not lo_t - PAIR_SIGMAS * sd <= t <= hi_t + PAIR_SIGMAS * sd:
        return None
    post = truncnorm((lo_t - t) / sd, (hi_t - t) / sd, loc=t, scale=sd)
    return float(post.mean()), float(post.var())


def face_thickness(faces: list[WallFace], config: dict) -> dict[int, Thickness]:
    """Thickness of every face (see the module docstring); O(F²) over the final faces only."""
    pairs: dict[int, list[tuple[float, float]]] = {f.id: [] for f in faces}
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
        t, v = np.array(ps).T
        w = 1.0 / np.maximum(v, 1e-12)
        out[fid] = Thickness(float((w * t).sum() / w.sum()), float(np.sqrt(1.0 / w.sum())), True)
    return out
