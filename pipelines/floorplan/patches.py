"""Per-frame wall patches in the Plane Parameter Space (issue item 2).

The wall candidates of a frame are clustered in (φ, d): first by azimuth, on a circular histogram of the
per-point normals (a wall facing ±180° is one cluster), then, with the cluster's mean normal, by
offset (parallel walls), then split where a gap opens along the wall (a piece too narrow to be a wall is
kept when it is a door jamb: it borders a door-wide gap to the next piece that the frame sees through).
Each cluster is refitted as a plane in the camera frame; its Gaussian is the covariance of that
least-squares fit (σ²(JᵀJ)⁻¹, shrinking with the number of points), not the spread of the point normals.
Its noise σ² adds the depth sensor's quantization variance at the patch's range to the residual variance
(floored at `fit_sigma_floor_m`), so a patch whose points all read one quantized depth still gets a
positive definite covariance. Patches that are not vertical, too small or too narrow/low to be walls are
rejected; so are degenerate ones (coincident or collinear points), counted as `degenerate_patches`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from pipelines.core.angles import wrap_angle
from pipelines.core.plane_space import (
    DegeneratePlaneError,
    PlaneFit,
    depth_quantization_variance,
    fit_plane_moments,
)
from pipelines.core.se3 import camera_heading
from pipelines.floorplan.wall_points import FramePoints

_MEAN_SHIFT_STEPS = 20  # at most this many mean-shift steps per cluster centre (they settle in a few)


@dataclass(frozen=True)
class _FrameFit:
    """What every patch of one frame is fitted with: the frame's rotation, the configuration, the size
    limits (`masked`: the mask path's), the stored depth step, the rejection counter, and `seen_g()`,
    all of the frame's valid samples in the gravity-aligned camera frame (built only for a jamb's gap)."""

    R: np.ndarray
    config: dict
    masked: bool
    min_pts: int
    depth_step_m: float
    counts: Counter[str] | None
    seen_g: Callable[[], np.ndarray]


@dataclass
class Patch:
    """A planar wall patch of one frame: the camera-frame fit and its inliers in the gravity-aligned
    camera frame (R·p, i.e. world orientation with the camera at the origin)."""

    fit: PlaneFit
    points_grav: np.ndarray  # (N, 3)


def _peaks(hist: np.ndarray, min_count: float, min_sep: int, circular: bool) -> np.ndarray:
    """Bin indices of the local maxima of a (smoothed) histogram, strongest first, at least min_sep apart."""
    k = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
    if circular:
        h = np.convolve(np.concatenate([hist[-2:], hist, hist[:2]]), k, mode="valid")
        prev, nxt = np.roll(h, 1), np.roll(h, -1)
    else:
        h = np.convolve(hist, k, mode="same")
        prev, nxt = np.r_[-1.0, h[:-1]], np.r_[h[1:], -1.0]
    cand = np.flatnonzero((h >= prev) & (h > nxt) & (h >= min_count))
    kept: list[int] = []
    for i in cand[np.argsort(-h[cand])]:
        gaps = [min(abs(i - j), len(h) - abs(i - j)) if circular else abs(i - j) for j in kept]
        if all(g >= min_sep for g in gaps):
            kept.append(int(i))
    return np.array(kept, dtype=int)


def _split_by_gaps(s: np.ndarray, gap: float) -> list[np.ndarray]:
    """Index groups of the positions s along a wall, split wherever consecutive positions are > gap apart."""
    order = np.argsort(s)
    cuts = np.flatnonzero(np.diff(s[order]) > gap) + 1
    return np.split(order, cuts)


def min_patch_points(fp: FramePoints, config: dict) -> int:
    """Fewest inlier samples of a patch in this frame's sample grid."""
    return max(int(config["min_patch_fraction"] * fp.wall.size), 20)


def extract_patches(
    fp: FramePoints, R_world_cam: np.ndarray, config: dict, masked: bool, counts: Counter[str] | None = None
) -> list[Patch]:
    """The frame's wall patches (see the module docstring); `masked` selects the mask-path size limits.
    Degenerate patches are counted in `counts["degenerate_patches"]` when given."""
    sel = fp.wall.ravel()
    P_c = fp.points_cam.reshape(-1, 3)[sel].astype(np.float64)
    N_l = fp.normals_level.reshape(-1, 3)[sel].astype(np.float64)
    min_pts = min_patch_points(fp, config)
    if len(P_c) < min_pts:
        return []
    P_g = P_c @ R_world_cam.T
    # azimuths relative to the camera's heading (the level frame): nothing here depends on the world's yaw
    phi = np.arctan2(N_l[:, 1], N_l[:, 0])
    bin_az = np.radians(config["azimuth_bin_deg"])
    n_bins = max(round(2 * np.pi / bin_az), 8)
    hist = np.bincount(((phi + np.pi) / (2 * np.pi) * n_bins).astype(int) % n_bins, minlength=n_bins)
    window = np.radians(config["azimuth_window_deg"])
    peaks = _peaks(hist.astype(float), min_pts / 4, max(int(window / bin_az), 1), circular=True)
    if not len(peaks):
        return []
    peak_phi = -np.pi + (peaks + 0.5) * (2 * np.pi / n_bins)
    # circular nearness as the cosine of the azimuth difference: no wrapping needed
    h_unit = N_l[:, :2] / np.hypot(N_l[:, 0], N_l[:, 1])[:, None]
    cos = h_unit @ np.stack([np.cos(peak_phi), np.sin(peak_phi)])
    # mean shift: each peak moves to the mean direction of the normals within the window until it
    # settles, so a count crossing a bin border (float rounding, a turned world) does not move a cluster
    for _ in range(_MEAN_SHIFT_STEPS):
        mean_dir = (cos > np.cos(window)).T.astype(float) @ h_unit
        moved = np.arctan2(mean_dir[:, 1], mean_dir[:, 0])
        settled = np.abs(wrap_angle(moved - peak_phi)).max() < 1e-9
        peak_phi = moved
        cos = h_unit @ np.stack([np.cos(peak_phi), np.sin(peak_phi)])
        if settled:
            break
    nearest = np.argmax(cos, axis=1)
    near = cos[np.arange(len(phi)), nearest] > np.cos(window)

    @cache
    def seen_g() -> np.ndarray:
        """All of the frame's valid samples in the gravity-aligned camera frame (built for a jamb's gap)."""
        p = fp.points_cam.reshape(-1, 3)
        return p[np.isfinite(p).all(axis=1)].astype(np.float64) @ R_world_cam.T

    ctx = _FrameFit(R_world_cam, config, masked, min_pts, fp.depth_step_m, counts, seen_g)
    patches: list[Patch] = []
    for k, az in enumerate(peak_phi + camera_heading(R_world_cam)):
        idx = np.flatnonzero(near & (nearest == k))
        if len(idx) >= min_pts:
            patches += _offset_clusters(P_c[idx], P_g[idx], az, ctx)
    return patches


def _sees_through(
    ctx: _FrameFit, n: np.ndarray, offset: float, gap: tuple[float, float], z: tuple[float, float]
) -> bool:
    """Whether the frame sees through the plane x·n = offset (gravity-aligned camera frame) between
    s = gap[0] and gap[1] along it and heights z: at least `min_pts` samples, and most of those whose ray
    crosses the plane there, lie behind it by more than `opening_margin_m` (an open door, the floor of
    the next room)."""
    P = ctx.seen_g()
    dn = P @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        k = offset / dn  # the ray of each sample crosses the plane at k·p
    cross = P * k[:, None]
    along = cross @ np.array([-n[1], n[0], 0.0])
    hit = (k > 0) & (along > gap[0]) & (along < gap[1]) & (cross[:, 2] > z[0]) & (cross[:, 2] < z[1])
    through = hit & ((dn - offset) * np.sign(offset) > ctx.config["opening_margin_m"])
    return int(through.sum()) >= max(ctx.min_pts, 0.5 * hit.sum())


def _jambs(
    s_groups: list[np.ndarray], z_groups: list[np.ndarray], n: np.ndarray, offset: float, ctx: _FrameFit
) -> list[bool]:
    """Per piece of a split patch (in order along it), whether it is a door jamb: narrower than `min_w`
    but beside a gap of door width (`split_gap_m` to `bridge_gap_m`) to the next piece of the same plane
    that the frame sees through (_sees_through). A door's gap splits the wall beside it into jambs too
    narrow to be patches when the lintel above it is out of view (docs/floorplan.md, step 6)."""
    config, min_w = ctx.config, _min_width(ctx.config, ctx.masked)
    narrow = [np.ptp(np.percentile(s, [2, 98])) < min_w for s in s_groups]  # the width _fit_patch measures
    jamb = [False] * len(s_groups)
    for k in range(len(s_groups) - 1):
        if not (narrow[k] or narrow[k + 1]):
            continue
        gap = (s_groups[k].max(), s_groups[k + 1].min())
        if not config["split_gap_m"] < gap[1] - gap[0] <= config["bridge_gap_m"]:
            continue
        zz = np.concatenate([z_groups[k], z_groups[k + 1]])
        if _sees_through(ctx, n, offset, gap, (zz.min(), zz.max())):
            jamb[k] |= narrow[k]
            jamb[k + 1] |= narrow[k + 1]
    return jamb


def _offset_clusters(P_c: np.ndarray, P_g: np.ndarray, az: float, ctx: _FrameFit) -> list[Patch]:
    """Split one azimuth cluster by offset along its mean normal, then by gaps, and fit each piece (door
    jambs with the narrower `jamb_min_width_m`)."""
    config = ctx.config
    n_bar = np.array([np.cos(az), np.sin(az), 0.0])
    d = P_g @ n_bar
    step = config["offset_bin_m"]
    lo = d.min()
    hist = np.bincount(((d - lo) / step).astype(int)).astype(float)
    inlier = config["inlier_m"]
    peaks = _peaks(hist, ctx.min_pts / 4, max(int(2 * inlier / step), 1), circular=False)
    u = np.array([-n_bar[1], n_bar[0], 0.0])
    out: list[Patch] = []
    for p in peaks:
        centre = lo + (p + 0.5) * step
        for _ in range(_MEAN_SHIFT_STEPS):  # mean shift, as for the azimuth
            moved = d[np.abs(d - centre) < 2 * inlier].mean()
            settled, centre = abs(moved - centre) < 1e-9, moved
            if settled:
                break
        members = np.flatnonzero(np.abs(d - centre) < 2 * inlier)
        s = P_g[members] @ u
        groups = _split_by_gaps(s, config["split_gap_m"])
        z = P_g[members, 2]
        jambs = _jambs([s[g] for g in groups], [z[g] for g in groups], n_bar, centre, ctx)
        for group, jamb in zip(groups, jambs, strict=True):
            patch = _fit_patch(P_c[members[group]], P_g[members[group]], ctx, jamb)
            if patch is not None:
                out.append(patch)
    return out


def _min_width(config: dict, masked: bool) -> float:
    """Narrowest patch along the wall: `mask_min_width_m` when a wall mask selects the pixels, else
    `min_patch_width_m`."""
    return config["mask_min_width_m"] if masked else config["min_patch_width_m"]


def _fit_patch(P_c: np.ndarray, P_g: np.ndarray, ctx: _FrameFit, jamb: bool = False) -> Patch | None:
    """Least-squares plane with one inlier pass; None when it is too small, degenerate, too narrow (a door
    jamb: under `jamb_min_width_m`) or not vertical. σ² is the residual variance plus the depth quantization
    variance at the patch's depths (`depth_step_m`, `depth_step_per_m2`), floored at `fit_sigma_floor_m`."""
    config, masked, min_pts = ctx.config, ctx.masked, ctx.min_pts
    if len(P_c) < min_pts:
        return None
    try:
        fit = fit_plane_moments(P_c)
        keep = np.abs(P_c @ fit.n - fit.d) < config["inlier_m"]
        if keep.sum() < min_pts:
            return None
        P_c, P_g = P_c[keep], P_g[keep]
        sensor_var = depth_quantization_variance(P_c[:, 2], ctx.depth_step_m, config["depth_step_per_m2"])
        fit = fit_plane_moments(P_c, sensor_var=sensor_var, sigma_floor=config["fit_sigma_floor_m"])
    except DegeneratePlaneError:
        if ctx.counts is not None:
            ctx.counts["degenerate_patches"] += 1
        return None
    n_w = ctx.R @ fit.n
    if abs(n_w[2]) > np.sin(np.radians(config["vertical_tol_deg"])):
        return None
    u = np.array([-n_w[1], n_w[0], 0.0]) / np.hypot(n_w[0], n_w[1])
    (s0, z0), (s1, z1) = np.percentile(np.column_stack([P_g @ u, P_g[:, 2]]), [2, 98], axis=0)
    min_w = config["jamb_min_width_m"] if jamb else _min_width(config, masked)
    min_h = config["mask_min_height_m"] if masked else config["min_patch_height_m"]
    if s1 - s0 < min_w or z1 - z0 < min_h:
        return None
    return Patch(fit, P_g)
