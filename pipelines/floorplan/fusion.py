"""World-frame wall observations with uncertainty (item 3) and their incremental association and fusion
into the wall map (item 4).

Each patch becomes a world PPS Gaussian whose covariance has two parts kept apart: the fit's own
(independent from frame to frame) and the pose's (first-order propagation of the 6×6 pose covariance,
correlated over time because localization errors are smooth). Within a window of `pose_correlation_s`
the pose part is treated as one shared error: the window's observations are fused by information and the
window keeps the mean pose covariance, not 1/N of it; windows are fused as independent Gaussians.
With the window at 0 this is the original Sigma-FP product of Gaussians.

Association looks only at the walls registered in the neighbouring (azimuth, offset) bins of the index,
with azimuth bins wrapping around ±180°, so the work per frame grows with the walls near the observation,
not with the map. A candidate must pass the χ² Mahalanobis gate and overlap (or nearly) along the wall;
the remaining candidate with the smallest Bhattacharyya distance takes the observation.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from pipelines.core.plane_space import (
    azimuth_difference,
    fuse_pps,
    pps_bhattacharyya,
    pps_mahalanobis_sq,
    pps_to_plane,
    world_pps_jacobians,
)
from pipelines.floorplan.patches import Patch

# Covariance of every observation under `weighting = "equal"`: θ 1°, φ 2°, d 5 cm.
EQUAL_COV = np.diag([np.radians(1.0) ** 2, np.radians(2.0) ** 2, 0.05**2])


@dataclass
class Observation:
    """One patch in the world: PPS mean, fit and pose covariance parts, its points, when it was seen."""

    pps: np.ndarray
    cov_fit: np.ndarray
    cov_pose: np.ndarray
    points: np.ndarray  # (N, 3) world inliers
    time: float
    frame: int

    @property
    def cov(self) -> np.ndarray:
        return self.cov_fit + self.cov_pose


def observe(patch: Patch, T: np.ndarray, cov_pose: np.ndarray, time: float, frame: int,
            config: dict) -> Observation | None:
    """The patch in the world with its propagated uncertainty; None when that is too large (dropped)."""
    pps, A, B = world_pps_jacobians(T, patch.fit.n, patch.fit.d)
    cov_fit = A @ patch.fit.cov @ A.T
    cov_p = B @ cov_pose @ B.T if config["pose_uncertainty"] else np.zeros((3, 3))
    if config["weighting"] == "equal":
        cov_fit, cov_p = EQUAL_COV.copy(), np.zeros((3, 3))
    else:
        total = cov_fit + cov_p
        if (np.sqrt(total[1, 1]) > np.radians(config["max_sigma_azimuth_deg"])
                or np.sqrt(total[2, 2]) > config["max_sigma_offset_m"]):
            return None
    return Observation(pps, cov_fit, cov_p, patch.points_grav + T[:3, 3], time, frame)


@dataclass
class WallFace:
    """One fused wall face: its PPS Gaussian, extent along the wall (s from `anchor`) and in z."""

    id: int
    anchor: np.ndarray  # (2,) world xy origin of s
    mean: np.ndarray
    cov: np.ndarray
    s_range: list[float]
    z_range: list[float]
    frames: int = 1
    last_frame: int = -1
    closed: tuple[np.ndarray, np.ndarray] | None = None
    window: dict = field(default_factory=dict)
    votes: object = None  # openings.VoteGrid, attached by the stage

    @property
    def normal(self) -> np.ndarray:
        return pps_to_plane(self.mean)[0]

    @property
    def direction(self) -> np.ndarray:
        """Unit horizontal direction along the wall, e_z × n."""
        n = self.normal
        u = np.array([-n[1], n[0]])
        return u / np.linalg.norm(u)

    def along(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy)[..., :2] - self.anchor) @ self.direction


class WallMap:
    """The map state of the stage: wall faces and their (azimuth, offset) bin index."""

    def __init__(self, config: dict):
        self.config = config
        self.faces: dict[int, WallFace] = {}
        self.index: dict[tuple[int, int], set[int]] = defaultdict(set)
        self._key: dict[int, tuple[int, int]] = {}
        self._next = 1
        self.n_phi = max(int(round(360.0 / config["bin_azimuth_deg"])), 3)
        self.comparisons = 0

    # -- index ------------------------------------------------------------------------------------
    def _bin(self, pps: np.ndarray) -> tuple[int, int]:
        i = int(np.floor((pps[1] + np.pi) / (2 * np.pi) * self.n_phi)) % self.n_phi
        return i, int(np.floor(pps[2] / self.config["bin_offset_m"]))

    def _register(self, face: WallFace) -> None:
        key = self._bin(face.mean)
        old = self._key.get(face.id)
        if old != key:
            if old is not None:
                self.index[old].discard(face.id)
            self.index[key].add(face.id)
            self._key[face.id] = key

    def remove(self, face_id: int) -> None:
        self.index[self._key.pop(face_id)].discard(face_id)
        del self.faces[face_id]

    def candidates(self, pps: np.ndarray) -> list[WallFace]:
        """Faces in the 3×3 neighbouring bins (azimuth wrapping around)."""
        i, j = self._bin(pps)
        ids = set()
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ids |= self.index.get(((i + di) % self.n_phi, j + dj), set())
        return [self.faces[k] for k in sorted(ids)]

    # -- association and fusion ---------------------------------------------------------------------
    def integrate(self, obs: Observation) -> WallFace:
        """Associate one observation and fuse it (or start a new face); returns the face."""
        best, best_b = None, np.inf
        for face in self.candidates(obs.pps):
            self.comparisons += 1
            if pps_mahalanobis_sq(obs.pps, obs.cov, face.mean, face.cov) > self.config["gate_chi2"]:
                continue
            s = face.along(obs.points)
            gap = max(s.min() - face.s_range[1], face.s_range[0] - s.max(), 0.0)
            if gap > self.config["overlap_gap_m"]:
                continue
            b = float(pps_bhattacharyya(obs.pps, obs.cov, face.mean, face.cov))
            if b < best_b:
                best, best_b = face, b
        if best is None:
            best = self._new_face(obs)
        else:
            self._fuse(best, obs)
        self._extend(best, obs)
        self._register(best)
        return best

    def _new_face(self, obs: Observation) -> WallFace:
        face = WallFace(self._next, obs.points[:, :2].mean(axis=0), obs.pps.copy(), obs.cov.copy(),
                        [np.inf, -np.inf], [np.inf, -np.inf], frames=1, last_frame=obs.frame)
        self._next += 1
        self._open_window(face, obs)
        self.faces[face.id] = face
        return face

    def _open_window(self, face: WallFace, obs: Observation) -> None:
        face.window = {"start": obs.time, "ref": obs.pps[1], "info": np.zeros((3, 3)), "eta": np.zeros(3),
                       "fit_info": np.zeros((3, 3)), "pose_sum": np.zeros((3, 3)), "n": 0}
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
            est = fuse_pps(np.stack([face.closed[0], est[0]]), np.stack([face.closed[1], est[1]]))
        face.mean, face.cov = est[0].copy(), est[1].copy()
        face.mean[1] = float(np.arctan2(np.sin(face.mean[1]), np.cos(face.mean[1])))

    def _fuse(self, face: WallFace, obs: Observation) -> None:
        if obs.time - face.window["start"] > self.config["pose_correlation_s"]:
            est = self._window_estimate(face)
            face.closed = est if face.closed is None else fuse_pps(
                np.stack([face.closed[0], est[0]]), np.stack([face.closed[1], est[1]]))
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
