"""World-frame wall observations with uncertainty (item 3) and their incremental association and fusion
into the wall map (item 4).

Each patch becomes a world PPS Gaussian whose covariance has two parts kept apart: the fit's own
(independent from frame to frame) and the pose's (first-order propagation of the 6×6 pose covariance,
correlated over time because localization errors are smooth). Within a window of `pose_correlation_s`
the pose part is treated as one shared error: the window's observations are fused by information and the
window keeps the mean pose covariance, not 1/N of it; windows are fused as independent Gaussians.
With the window at 0 this is the original Sigma-FP product of Gaussians.

Nothing depends on where the world origin is (docs/floorplan.md derives why): a plane's offset from a
far origin is uncertain by the heading error times the lever arm, and strongly correlated with its
azimuth. So every observation is expressed with its offset measured from its own centre (its points'
centroid at z = 0), and every face from its anchor (where it was first seen). Gating, association and
fusion compare the two at the face's anchor, through the first-order shift of the origin
(pipelines.core.plane_space.shift_pps_origin); the output is converted to the world origin once, at the
end (`WallFace.mean`, `WallFace.cov`).

Association looks only at the walls registered in the neighbouring cells of a spatial index keyed by
azimuth bin and by the `index_cell_m` cells a face's extent passes through (azimuth bins wrap around
±180°), so the work per frame grows with the walls near the observation, not with the map. A
candidate must pass the χ² Mahalanobis gate and overlap (or nearly) along the wall; the remaining
candidate with the smallest Bhattacharyya distance takes the observation. A face seen in
two places of one wall starts as two faces (they did not overlap yet); as soon as the face that took an
observation has grown to overlap (or nearly) a neighbour that passes the same χ² gate with it, the two
are fused into one face (`WallMap.merge_neighbours`), so one wall face never stays split in two.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field, replace

import numpy as np

from pipelines.core.plane_space import (
    azimuth_difference,
    fuse_pps,
    is_positive_definite,
    pps_bhattacharyya,
    pps_mahalanobis_sq,
    pps_to_plane,
    shift_pps_origin,
    world_pps_jacobians,
    wrap_angle,
)
from pipelines.core.pose_uncertainty import random_walk_difference_covariance
from pipelines.floorplan.patches import Patch

# Cells around an observation's own whose faces are candidates: 2 cells (2 m by default) beyond the
# 4σ reach of the χ² gate at the largest offset σ an observation may have (`max_sigma_offset_m` 0.3 m).
_INDEX_REACH = 2
# Covariance of every observation under `weighting = "equal"`: θ 1°, φ 2°, d 5 cm.
EQUAL_COV = np.diag([np.radians(1.0) ** 2, np.radians(2.0) ** 2, 0.05**2])


@dataclass
class Observation:
    """One patch in the world: PPS mean (its offset measured from `origin`), fit and pose covariance
    parts, its points, when it was seen."""

    pps: np.ndarray
    cov_fit: np.ndarray
    cov_pose: np.ndarray
    origin: np.ndarray  # (3,) world point the offset is measured from
    points: np.ndarray  # (N, 3) world inliers
    time: float
    frame: int

    @property
    def cov(self) -> np.ndarray:
        return self.cov_fit + self.cov_pose

    def at(self, origin: np.ndarray) -> Observation:
        """The same observation with its offset measured from `origin` (covariances to first order)."""
        pps, J = shift_pps_origin(self.pps, np.asarray(origin) - self.origin)
        return replace(
            self, pps=pps, cov_fit=J @ self.cov_fit @ J.T, cov_pose=J @ self.cov_pose @ J.T, origin=origin
        )


def observe(
    patch: Patch, T: np.ndarray, cov_pose: np.ndarray, time: float, frame: int, config: dict
) -> Observation | None:
    """The patch in the world with its propagated uncertainty, its offset measured from its own centre;
    None (dropped) when that uncertainty is too large (σ of the azimuth, σ of the wall's position at the
    patch), or when the fit's part is not positive definite: the fusion inverts it as information."""
    points = patch.points_grav + T[:3, 3]
    origin = np.array([*points[:, :2].mean(axis=0), 0.0])
    T_local = T.copy()
    T_local[:3, 3] -= origin
    pps, A, B = world_pps_jacobians(T_local, patch.fit.n, patch.fit.d)
    cov_fit = A @ patch.fit.cov @ A.T
    if not is_positive_definite(cov_fit):
        return None
    cov_p = B @ cov_pose @ B.T if config["pose_uncertainty"] else np.zeros((3, 3))
    if config["weighting"] == "equal":
        cov_fit, cov_p = EQUAL_COV.copy(), np.zeros((3, 3))
    else:
        total = cov_fit + cov_p
        if (
            np.sqrt(total[1, 1]) > np.radians(config["max_sigma_azimuth_deg"])
            or np.sqrt(total[2, 2]) > config["max_sigma_offset_m"]
        ):
            return None
    return Observation(pps, cov_fit, cov_p, origin, points, time, frame)


def _fuse2(
    a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Product of two independent PPS Gaussians (mean, cov)."""
    return fuse_pps(np.stack([a[0], b[0]]), np.stack([a[1], b[1]]))


def _add_info(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """Sum of two information matrices, either of which may be absent (None)."""
    return b if a is None else a if b is None else a + b


@dataclass
class WallFace:
    """One fused wall face: its PPS Gaussian with the offset measured from `anchor` (`local_mean`,
    `local_cov`), extent along the wall (s from `anchor`) and in z."""

    id: int
    anchor: np.ndarray  # (2,) world xy origin of s and of the local offset
    local_mean: np.ndarray
    local_cov: np.ndarray
    s_range: list[float]
    z_range: list[float]
    frames: int = 1
    last_frame: int = -1
    closed: tuple[np.ndarray, np.ndarray] | None = None
    closed_fit_info: np.ndarray | None = None  # information of the closed part's fit errors alone
    window: dict = field(default_factory=dict)
    votes: object = None  # openings.VoteGrid, attached by the stage (anything with absorb(other, shift))

    @property
    def origin(self) -> np.ndarray:
        """The anchor as a world point (z = 0): what the local offset is measured from."""
        return np.array([self.anchor[0], self.anchor[1], 0.0])

    @property
    def mean(self) -> np.ndarray:
        """World PPS (offset from the world origin)."""
        return shift_pps_origin(self.local_mean, -self.origin)[0]

    @property
    def cov(self) -> np.ndarray:
        """World PPS covariance (first order)."""
        J = shift_pps_origin(self.local_mean, -self.origin)[1]
        return J @ self.local_cov @ J.T

    @property
    def fit_cov(self) -> np.ndarray:
        """Local covariance of the face's fit errors alone (all its observations', pose errors left out); a
        face made whole, not from observations, has no such split and is all fit."""
        if not self.window:
            return self.local_cov
        return np.linalg.inv(_add_info(self.window["fit_info"], self.closed_fit_info))

    @property
    def normal(self) -> np.ndarray:
        return pps_to_plane(self.local_mean)[0]

    @property
    def direction(self) -> np.ndarray:
        """Unit horizontal direction along the wall, e_z × n."""
        n = self.normal
        u = np.array([-n[1], n[0]])
        return u / np.linalg.norm(u)

    def along(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy)[..., :2] - self.anchor) @ self.direction

    @property
    def seen_area(self) -> float:
        """Area of wall the face was seen over (m²): its extent along the wall times its height."""
        return max(self.s_range[1] - self.s_range[0], 0.0) * max(self.z_range[1] - self.z_range[0], 0.0)


def _placed_and_seen(face: WallFace, config: dict) -> bool:
    """Placed within `max_wall_sigma_m` where it was seen (1σ of its offset, pose errors included) and
    seen over at least `min_wall_area_m2`."""
    return (
        float(np.sqrt(face.fit_cov[2, 2])) <= config["max_wall_sigma_m"]
        and face.seen_area >= config["min_wall_area_m2"]
    )


def has_wall_evidence(face: WallFace, config: dict) -> bool:
    """Whether a fused face is a wall by its own evidence (docs/floorplan.md, "Which faces are walls"):
    placed and seen like one (`_placed_and_seen`) in `min_observations` frames or more. A strip seen in
    many frames, or a face the poses leave uncertain, is no wall however often it was seen."""
    return face.frames >= config["min_observations"] and _placed_and_seen(face, config)


def is_glimpse(face: WallFace, config: dict) -> bool:
    """A face placed and seen like a wall but in fewer than `min_observations` frames: a wall only if the
    walls around it say so (refine.bounded_glimpses)."""
    return face.frames < config["min_observations"] and _placed_and_seen(face, config)


class WallMap:
    """The map state of the stage: wall faces and their spatial index (azimuth bin, xy cell)."""

    def __init__(self, config: dict, accumulating_pose_errors: bool = False):
        self.config = config
        self.accumulating = accumulating_pose_errors
        self.faces: dict[int, WallFace] = {}
        self.index: dict[tuple[int, int, int], set[int]] = defaultdict(set)
        self._keys: dict[int, set[tuple[int, int, int]]] = {}
        self._next = 1
        self.n_phi = max(round(360.0 / config["bin_azimuth_deg"]), 3)
        self.comparisons = 0

    # -- index ------------------------------------------------------------------------------------
    def _azimuth_bin(self, phi: float) -> int:
        return int(np.floor((phi + np.pi) / (2 * np.pi) * self.n_phi)) % self.n_phi

    def _cells(self, a: np.ndarray, b: np.ndarray) -> set[tuple[int, int]]:
        """The index cells the segment a → b (xy) passes through, sampled every half cell."""
        cell = self.config["index_cell_m"]
        n = max(int(np.ceil(2 * np.linalg.norm(b - a) / cell)), 1)
        pts = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        return set(map(tuple, np.floor(pts / cell).astype(int).tolist()))

    def _register(self, face: WallFace) -> None:
        """Index the face under its azimuth bin and every cell along its extent (± `overlap_gap_m`)."""
        gap = self.config["overlap_gap_m"]
        u = face.direction
        a, b = face.anchor + (face.s_range[0] - gap) * u, face.anchor + (face.s_range[1] + gap) * u
        i = self._azimuth_bin(face.local_mean[1])
        keys = {(i, cx, cy) for cx, cy in self._cells(a, b)}
        old = self._keys.get(face.id, set())
        for k in old - keys:
            self.index[k].discard(face.id)
        for k in keys - old:
            self.index[k].add(face.id)
        self._keys[face.id] = keys

    def remove(self, face_id: int) -> None:
        for k in self._keys.pop(face_id, set()):
            self.index[k].discard(face_id)
        del self.faces[face_id]

    def _gap(self, face: WallFace, s: np.ndarray) -> float:
        """Gap along `face` between its extent and positions s (0 when they overlap)."""
        return max(float(np.min(s)) - face.s_range[1], face.s_range[0] - float(np.max(s)), 0.0)

    def _bin_reach(self, sigma_phi: float) -> int:
        """Azimuth bins on each side that hold every face the χ² gate could pass for an estimate of azimuth
        std `sigma_phi`: the gate reaches √gate_chi2 · √(σ² + σ_max²), σ_max the largest azimuth std an
        observation may keep (`max_sigma_azimuth_deg`); so which faces are compared never depends on where
        the world's bin borders fall (at least the neighbouring bin on each side)."""
        reach = np.sqrt(self.config["gate_chi2"]) * np.hypot(
            sigma_phi, np.radians(self.config["max_sigma_azimuth_deg"])
        )
        return min(max(int(np.ceil(reach / (2 * np.pi / self.n_phi))), 1), self.n_phi // 2)

    def candidates(self, phi: float, sigma_phi: float, a: np.ndarray, b: np.ndarray) -> list[WallFace]:
        """Faces indexed in the azimuth bins the gate reaches from (phi, sigma_phi) (wrapping around) and
        within `_INDEX_REACH` cells of the segment a → b (xy): every face within that many cells of it,
        wherever the cell borders lie."""
        i = self._azimuth_bin(phi)
        reach = range(-_INDEX_REACH, _INDEX_REACH + 1)
        cells = {(cx + dx, cy + dy) for cx, cy in self._cells(a, b) for dx in reach for dy in reach}
        k = self._bin_reach(sigma_phi)
        bins = {(i + di) % self.n_phi for di in range(-k, k + 1)}
        ids = set().union(*(self.index.get((k, cx, cy), ()) for k in bins for cx, cy in cells))
        return [self.faces[k] for k in sorted(ids)]

    def _observation_candidates(self, obs: Observation) -> list[WallFace]:
        n = pps_to_plane(obs.pps)[0]
        u = np.array([-n[1], n[0]]) / max(float(np.hypot(n[0], n[1])), 1e-12)
        s = (obs.points[:, :2] - obs.origin[:2]) @ u
        a, b = obs.origin[:2] + s.min() * u, obs.origin[:2] + s.max() * u
        return self.candidates(obs.pps[1], float(np.sqrt(obs.cov[1, 1])), a, b)

    # -- association and fusion ---------------------------------------------------------------------
    def integrate(self, obs: Observation) -> WallFace:
        """Associate one observation and fuse it (or start a new face); returns the face. Each candidate
        is compared with the observation shifted to the candidate's anchor."""
        best, best_obs, best_b = None, obs, np.inf
        for face in self._observation_candidates(obs):
            self.comparisons += 1
            local = obs.at(face.origin)
            fits = (local.cov_fit, face.fit_cov) if self.accumulating else None
            gate = self._gate_sq(local.pps, local.cov, face.local_mean, face.local_cov, fits)
            if gate > self.config["gate_chi2"]:
                continue
            if self._gap(face, face.along(obs.points)) > self.config["overlap_gap_m"]:
                continue
            b = float(pps_bhattacharyya(local.pps, local.cov, face.local_mean, face.local_cov))
            if b < best_b:
                best, best_obs, best_b = face, local, b
        if best is None:
            best = self._new_face(obs)
        else:
            self._fuse(best, best_obs)
        self._extend(best, obs)
        self.merge_neighbours(best)
        self._register(best)
        return best

    def _gate_sq(
        self,
        x: np.ndarray,
        cov_x: np.ndarray,
        y: np.ndarray,
        cov_y: np.ndarray,
        fits: tuple[np.ndarray, np.ndarray] | None,
    ) -> float:
        """The χ² gate's squared Mahalanobis distance of two estimates of a wall (PPS means, whole
        covariances, and under accumulating errors their fit covariances `fits`; None otherwise, as each
        costs a matrix inverse per comparison). Stationary pose errors count as independent: the whole
        covariances add. Accumulating ones share the earlier error, so only the fit errors and the drift
        between the two count (core.pose_uncertainty.random_walk_difference_covariance): two walls a
        drifting pose moved together are not taken for one because each alone is uncertain."""
        if fits is None:
            return float(pps_mahalanobis_sq(x, cov_x, y, cov_y))
        fit_x, fit_y = fits
        S = random_walk_difference_covariance(fit_x, cov_x - fit_x, fit_y, cov_y - fit_y)
        return float(pps_mahalanobis_sq(x, S, y, np.zeros((3, 3))))

    def _ends(self, face: WallFace) -> np.ndarray:
        return face.anchor + np.outer(face.s_range, face.direction)

    def merge_neighbours(self, face: WallFace) -> None:
        """Fuse into `face` every neighbour with the same orientation that passes the χ² gate against it and
        overlaps it (or leaves at most `overlap_gap_m`): two pieces of one wall face seen apart at first."""
        for other in self.candidates(
            face.local_mean[1], float(np.sqrt(face.local_cov[1, 1])), *self._ends(face)
        ):
            if other.id == face.id or not np.isfinite(other.s_range[0]):
                continue
            self.comparisons += 1
            mean, J = shift_pps_origin(other.local_mean, face.origin - other.origin)
            gate = self._gate_sq(
                face.local_mean,
                face.local_cov,
                mean,
                J @ other.local_cov @ J.T,
                (face.fit_cov, J @ other.fit_cov @ J.T) if self.accumulating else None,
            )
            if gate > self.config["gate_chi2"]:
                continue
            if self._gap(face, face.along(self._ends(other))) > self.config["overlap_gap_m"]:
                continue
            self._absorb(face, other)

    def _absorb(self, face: WallFace, other: WallFace) -> None:
        """Fuse `other` into `face` and drop it. Their open windows share one pose error when they started
        within `pose_correlation_s` and are pooled, else the older one is closed first; the closed parts
        are averaged by information but keep the smaller of the two covariances, not their product (the two
        pieces were seen along the same trajectory, with the same pose errors). `other`'s estimates are
        first shifted to `face`'s anchor."""
        self._rebase(other, face.origin)
        wa, wb = face.window, other.window
        if abs(wa["start"] - wb["start"]) <= self.config["pose_correlation_s"]:
            shift = np.zeros(3)
            shift[1] = wa["ref"] + azimuth_difference(wb["ref"], wa["ref"]) - wb["ref"]
            wa["eta"] = wa["eta"] + wb["eta"] + wb["info"] @ shift
            for k in ("info", "fit_info", "pose_sum", "n"):
                wa[k] = wa[k] + wb[k]
            wa["start"] = min(wa["start"], wb["start"])
            closed_b, closed_fit_b = other.closed, other.closed_fit_info
        else:
            est_b = self._window_estimate(other)
            closed_b = est_b if other.closed is None else _fuse2(other.closed, est_b)
            closed_fit_b = _add_info(other.closed_fit_info, wb["fit_info"])
        face.closed_fit_info = _add_info(face.closed_fit_info, closed_fit_b)
        if closed_b is not None and face.closed is not None:
            # both pieces were seen along the same trajectory: their pose errors are shared, so merging
            # moves the mean but claims no information beyond the better of the two
            mean = _fuse2(face.closed, closed_b)[0]
            better = min((face.closed[1], closed_b[1]), key=np.linalg.det)
            face.closed = (mean, better.copy())
        elif closed_b is not None:
            face.closed = closed_b
        self._update_estimate(face)
        s = face.along(self._ends(other))
        face.s_range = [min(face.s_range[0], s.min()), max(face.s_range[1], s.max())]
        face.z_range = [min(face.z_range[0], other.z_range[0]), max(face.z_range[1], other.z_range[1])]
        face.frames += other.frames
        face.last_frame = max(face.last_frame, other.last_frame)
        if face.votes is not None and other.votes is not None:
            face.votes.absorb(other.votes, float(face.along(other.anchor)))
        elif face.votes is None:
            face.votes = other.votes
        self.remove(other.id)

    @staticmethod
    def _rebase(face: WallFace, origin: np.ndarray) -> None:
        """Measure the offsets of `face`'s estimates (open window, closed part, current estimate) from
        `origin` instead of its anchor, to first order; its anchor and extent stay (they place its votes
        and its extent along the wall). Information matrices transform with J⁻¹: Λ' = J⁻ᵀ Λ J⁻¹."""
        delta = origin - face.origin
        w = face.window
        mean_w = np.linalg.solve(w["info"], w["eta"])
        mean_w, J = shift_pps_origin(mean_w, delta)
        J_inv = np.linalg.inv(J)
        w["info"] = J_inv.T @ w["info"] @ J_inv
        w["eta"] = w["info"] @ mean_w
        w["fit_info"] = J_inv.T @ w["fit_info"] @ J_inv
        w["pose_sum"] = J @ w["pose_sum"] @ J.T
        if face.closed is not None:
            mean_c, J_c = shift_pps_origin(face.closed[0], delta)
            face.closed = (mean_c, J_c @ face.closed[1] @ J_c.T)
        if face.closed_fit_info is not None:
            face.closed_fit_info = J_inv.T @ face.closed_fit_info @ J_inv
        face.local_mean, J_m = shift_pps_origin(face.local_mean, delta)
        face.local_cov = J_m @ face.local_cov @ J_m.T

    def _new_face(self, obs: Observation) -> WallFace:
        """A face anchored at the centroid of the observation's points (on the wall: the extent along it
        is measured from there)."""
        obs = obs.at(np.array([*obs.points[:, :2].mean(axis=0), 0.0]))
        face = WallFace(
            self._next,
            obs.origin[:2].copy(),
            obs.pps.copy(),
            obs.cov.copy(),
            [np.inf, -np.inf],
            [np.inf, -np.inf],
            frames=1,
            last_frame=obs.frame,
        )
        self._next += 1
        self._open_window(face, obs)
        self.faces[face.id] = face
        return face

    def _open_window(self, face: WallFace, obs: Observation) -> None:
        face.window = {
            "start": obs.time,
            "ref": obs.pps[1],
            "info": np.zeros((3, 3)),
            "eta": np.zeros(3),
            "fit_info": np.zeros((3, 3)),
            "pose_sum": np.zeros((3, 3)),
            "n": 0,
        }
        self._add_to_window(face, obs)

    def _add_to_window(self, face: WallFace, obs: Observation) -> None:
        w = face.window
        z = obs.pps.copy()
        z[1] = w["ref"] + azimuth_difference(z[1], w["ref"])
        info = np.linalg.inv(obs.cov)
        w["info"] += info
        w["eta"] += info @ z
        w["fit_info"] += np.linalg.inv(obs.cov_fit)
        w["pose_sum"] += obs.cov_pose
        w["n"] += 1
        self._update_estimate(face)

    def _window_estimate(self, face: WallFace) -> tuple[np.ndarray, np.ndarray]:
        w = face.window
        mean = np.linalg.solve(w["info"], w["eta"])
        return mean, np.linalg.inv(w["fit_info"]) + w["pose_sum"] / w["n"]

    def _update_estimate(self, face: WallFace) -> None:
        est = self._window_estimate(face)
        if face.closed is not None:
            est = _fuse2(face.closed, est)
        face.local_mean, face.local_cov = est[0].copy(), est[1].copy()
        face.local_mean[1] = float(wrap_angle(face.local_mean[1]))

    def _fuse(self, face: WallFace, obs: Observation) -> None:
        if obs.time - face.window["start"] > self.config["pose_correlation_s"]:
            est = self._window_estimate(face)
            face.closed = est if face.closed is None else _fuse2(face.closed, est)
            face.closed_fit_info = _add_info(face.closed_fit_info, face.window["fit_info"])
            self._open_window(face, obs)
        else:
            self._add_to_window(face, obs)
        if obs.frame != face.last_frame:
            face.frames += 1
            face.last_frame = obs.frame

    def _extend(self, face: WallFace, obs: Observation) -> None:
        s0, s1 = np.percentile(face.along(obs.points), [1, 99])
        z0, z1 = np.percentile(obs.points[:, 2], [1, 99])
        face.s_range = [min(face.s_range[0], s0), max(face.s_range[1], s1)]
        face.z_range = [min(face.z_range[0], z0), max(face.z_range[1], z1)]
