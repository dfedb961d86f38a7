"""The `floorplan` stage: Sigma-FP, streamed frame by frame, only the wall faces kept in memory."""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.core.pose_uncertainty import isotropic_pose_covariance, pose_errors_accumulate
from pipelines.errors import BadInputError
from pipelines.floorplan.artifacts import write_artifacts
from pipelines.floorplan.fusion import WallFace, WallMap, has_wall_evidence, is_glimpse, observe
from pipelines.floorplan.openings import (
    VoteGrid,
    cast_votes,
    extract_openings,
    first_wall_hit,
    nearest_around,
)
from pipelines.floorplan.patches import extract_patches
from pipelines.floorplan.refine import FloorPlan, bounded_glimpses, build_floorplan
from pipelines.floorplan.thickness import face_thickness
from pipelines.floorplan.wall_points import FramePoints, WallMasks, frame_points, grid_rays, stride_for
from pipelines.io.artifacts import StageOutput
from pipelines.io.frames import FrameLoop, tick
from pipelines.io.inputs import DETECTIONS, DETECTIONS_INPUT, SCAN, DetectionsSource, Input
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Frame, Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.floorplan import STAGE_DIR

STAGE = STAGE_DIR
INPUTS = (Input(SCAN), DETECTIONS_INPUT)  # wall stuff masks from the detections (refined or the scan's)
OUTPUTS = (STAGE,)
_Z_BIN_M = 0.02
_Z_LIMIT_M = 20.0
_MIN_LEVEL_SAMPLES = 50  # floor/ceiling samples needed before their histogram mode is trusted
_LEVEL_NORMAL_Z = 0.95
_LEVEL_SHARE = 0.1  # a height level counts when it has this share of the strongest level's samples


class FloorplanBuilder:
    """The stage's whole state: the wall map, per-face opening votes, floor/ceiling height histograms."""

    def __init__(self, scan: Scan, config: dict, detections: DetectionsSource):
        self.config = config
        self.camera = scan.camera
        self.masks = WallMasks.open(detections) if config["wall_mask"] == "auto" else None
        self.accumulating = config["pose_errors"] == "accumulating" or (
            config["pose_errors"] == "auto" and pose_errors_accumulate(scan.pose_covs)
        )
        self.map = WallMap(config, self.accumulating)
        sigma_t, sigma_r = config["pose_sigma"]
        self.default_cov = isotropic_pose_covariance(sigma_t, np.radians(sigma_r))
        n = int(2 * _Z_LIMIT_M / _Z_BIN_M)
        self.levels = np.zeros((2, n), np.int64)  # floor-facing, ceiling-facing samples by height
        self.timings: dict[str, float] = defaultdict(float)
        self.frames = 0
        self.observations = 0
        self.dropped = 0
        self.patch_counts: Counter[str] = Counter()  # rejected patches by reason (degenerate_patches)
        self.floor_std = float("nan")  # the floor height's std, set by finish()

    def tick(self, step: str, t0: float) -> float:
        return tick(self.timings, step, t0)

    def add_frame(self, frame: Frame) -> None:
        """Process one decoded frame: wall points → patches → world observations → fusion → opening votes."""
        t = time.perf_counter()
        T = frame.T_world_cam
        R = T[:3, :3]
        mask = None if self.masks is None else self.masks.mask(frame.frame, frame.depth.shape)
        fp = frame_points(frame.depth, self.camera, R, self.config, mask)
        self._levels(fp, T)
        t = self.tick("wall_points", t)
        patches = extract_patches(fp, R, self.config, masked=mask is not None, counts=self.patch_counts)
        t = self.tick("patches", t)
        cov = frame.pose_cov if frame.pose_cov is not None else self.default_cov
        seen = {}
        for patch in patches:
            obs = observe(patch, T, cov, frame.timestamp, frame.frame, self.config)
            if obs is None:
                self.dropped += 1
                continue
            face = self.map.integrate(obs)
            if face.votes is None:
                face.votes = VoteGrid(self.config["opening_cell_m"])
            seen[face.id] = face
            self.observations += 1
        seen = {k: f for k, f in seen.items() if k in self.map.faces}  # some were merged into others
        t = self.tick("fusion", t)
        if seen:
            s = stride_for(self.camera, self.config)
            rays = grid_rays(self.camera, s).reshape(-1, 3)
            rays_w = rays @ R.T  # float64: float32 world rays round differently in a turned world
            ray_norm = np.linalg.norm(rays, axis=1)  # rotation-invariant; the same for every face
            grid = frame.depth[::s, ::s]
            near = nearest_around(grid).ravel()
            depth = grid.ravel()
            maybe_glass = ~(np.isfinite(depth) & (depth > 0)) & (near > 0)  # invalid, in the sensor's view
            first = first_wall_hit(
                self.map.faces.values(), rays_w, T[:3, 3], maybe_glass, self.config["max_depth_m"]
            )
            for face in seen.values():
                cast_votes(
                    face,
                    rays_w,
                    ray_norm,
                    T[:3, 3],
                    depth,
                    near,
                    first,
                    self._z_bounds(face),
                    self.config,
                    cov if self.config["pose_uncertainty"] else None,
                )
        self.tick("openings", t)
        self.frames += 1

    def _levels(self, fp: FramePoints, T: np.ndarray) -> None:
        """Histogram the heights of floor-facing and ceiling-facing samples."""
        nz = fp.normals_level[..., 2]
        z = fp.points_cam @ T[:3, :3][2].astype(np.float32) + T[2, 3]
        for k, sel in enumerate(
            (fp.normal_ok & (nz > _LEVEL_NORMAL_Z), fp.normal_ok & (nz < -_LEVEL_NORMAL_Z))
        ):
            idx = ((z[sel] + _Z_LIMIT_M) / _Z_BIN_M).astype(int)
            idx = idx[(idx >= 0) & (idx < self.levels.shape[1])]
            self.levels[k] += np.bincount(idx, minlength=self.levels.shape[1])

    def floor_ceiling(self) -> tuple[float, float]:
        """Floor and ceiling heights: the lowest floor-facing and the highest ceiling-facing level seen in
        quantity (≥ _LEVEL_SHARE of the strongest one: worktops and tables lie above the floor, cabinet
        bottoms below the ceiling, and in a kitchen they can outnumber it); without enough samples, the
        walls' extent. The ceiling is never below the top of a wall."""
        faces = list(self.map.faces.values())
        z_lo = min((f.z_range[0] for f in faces), default=0.0)
        z_hi = max((f.z_range[1] for f in faces), default=2.5)
        out = []
        for k, fallback in ((0, z_lo), (1, z_hi)):
            h = self.levels[k]
            if h.sum() < _MIN_LEVEL_SAMPLES:
                out.append(fallback)
                continue
            strong = np.flatnonzero(h >= _LEVEL_SHARE * h.max())
            out.append(float((strong[0 if k == 0 else -1] + 0.5) * _Z_BIN_M - _Z_LIMIT_M))
        return out[0], max(out[1], z_hi, out[0] + 1.0)

    def floor_sigma(self, floor: float) -> float:
        """Std of the floor-facing sample heights within `level_band_m` of the floor (depth noise, pose tilt
        and a floor that is not flat); `level_band_m` itself without enough samples."""
        band = self.config["level_band_m"]
        h = self.levels[0]
        z = (np.arange(len(h)) + 0.5) * _Z_BIN_M - _Z_LIMIT_M
        near = np.abs(z - floor) <= band
        if h[near].sum() < _MIN_LEVEL_SAMPLES:
            return band
        w = h[near] / h[near].sum()
        return float(np.sqrt(w @ (z[near] - w @ z[near]) ** 2 + _Z_BIN_M**2 / 12))

    def _z_bounds(self, face: WallFace) -> tuple[float, float]:
        if self.levels[0].sum() >= _MIN_LEVEL_SAMPLES and self.levels[1].sum() >= _MIN_LEVEL_SAMPLES:
            floor, ceiling = self.floor_ceiling()
            return floor + 0.02, ceiling - 0.02
        return face.z_range[0] - 0.5, face.z_range[1] + 0.5

    def finish(self) -> FloorPlan:
        """Global refinement of the map into the floor plan."""
        t = time.perf_counter()
        faces = [f for f in self.map.faces.values() if has_wall_evidence(f, self.config)]
        glimpses = [f for f in self.map.faces.values() if is_glimpse(f, self.config)]
        floor, ceiling = self.floor_ceiling()
        faces += bounded_glimpses(faces, glimpses, self.config, (floor, ceiling))
        thickness = face_thickness(faces, self.config)
        openings = {f.id: extract_openings(f.votes, floor, self.config) for f in faces if f.votes is not None}
        self.floor_std = self.floor_sigma(floor)
        plan = build_floorplan(faces, thickness, openings, floor, self.floor_std, ceiling, self.config)
        self.tick("refine", t)
        return plan


@dataclass(frozen=True)
class Inputs:
    """What the floor plan reads: the scan (depth, poses) and the detections whose `wall` masks pick the
    wall pixels (OUT/detections of refine-detections; None: the scan's own)."""

    scan: Scan
    detections: DetectionsSource | None = None


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Build the floor plan of the scan into OUT/floorplan/ (skipped when up to date unless `force`)."""
    progress = progress or SilentProgress()
    scan = inputs.scan
    if not scan.has_depth:
        raise BadInputError(
            scan.root / FRAMES_PARQUET, "the floor plan needs depth images (column depth is empty)"
        )
    source = inputs.detections or DetectionsSource.of_scan(scan.root)
    read = list(dict.fromkeys([scan.root, source.root]))
    artifacts = {SCAN: scan.root, DETECTIONS: source.artifact()}
    with StageOutput(out_dir, STAGE, config, inputs=read, artifacts=artifacts, force=force) as st:
        if st.up_to_date:
            return st.result
        builder = FloorplanBuilder(scan, config, source)
        loop = FrameLoop(scan, progress, "floor plan", config["max_skipped_share"], strict=strict)
        with loop:
            for frame in loop.frames(rgb=False):
                builder.add_frame(frame)
        loop.require(builder.frames)
        plan = builder.finish()
        t = time.perf_counter()
        write_artifacts(plan, st.dir)
        builder.tick("write", t)
        st.counts.update({
            "frames": builder.frames, "skipped_frames": loop.skipped,
            "observations": builder.observations,
            "dropped_observations": builder.dropped,
            "degenerate_patches": builder.patch_counts["degenerate_patches"],
            "faces": len(builder.map.faces),
            "walls": len(plan.walls), "doors": sum(o.kind == "door" for o in plan.openings),
            "windows": sum(o.kind == "window" for o in plan.openings), "rooms": len(plan.rooms),
            "wall_mask": builder.masks is not None, "floor_z": round(plan.floor, 3),
            "floor_sigma_m": round(builder.floor_std, 4),
            "ceiling_z": round(plan.ceiling, 3), "fps": loop.fps(builder.frames),
            "association_comparisons": builder.map.comparisons,
            "pose_errors": "accumulating" if builder.accumulating else "stationary",
        })  # fmt: skip
        st.timings_s.update({k: round(v, 4) for k, v in builder.timings.items()})
        loop.record(st.timings_s, st.warnings)
    return st.result
