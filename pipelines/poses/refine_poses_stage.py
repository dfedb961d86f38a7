"""`semmap refine-poses SCAN DST`: the scan again, with poses smoothed against its own depth.

Every frame's depth becomes a small world cloud under its given pose (registration.world_cloud); each
frame is registered by ICP to the next few frames and to later frames seen from the same place
(registration.candidate_pairs, .measure); the given poses, as priors with their covariances, and the
registrations are fused by pipelines/core/pose_graph.py. A localizer's error (AMCL, a few centimetres,
correlated over seconds) is then averaged over every frame the registrations tie together.

DST is a scan folder: frames.parquet with the refined T_world_cam and their posterior pose_cov, every
other entry of SCAN (scan.json, images, detections, masks, gt/) an absolute symlink to the original.
DST's manifest.json records the run, which is skipped when up to date. Written all or nothing; broken
frames are skipped with a warning (their poses are kept as given) or, with `strict`, fail the run.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from pipelines.core.pose_graph import smooth
from pipelines.core.pose_uncertainty import isotropic_pose_covariance
from pipelines.errors import BadInputError
from pipelines.io.artifacts import MANIFEST, StageOutput, read_manifest
from pipelines.io.frames import FrameLoop
from pipelines.io.inputs import SCAN, Input
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.scan import FRAMES
from pipelines.poses.registration import candidate_pairs, measure, world_cloud

STAGE = "refine-poses"
INPUTS = (Input(SCAN),)
OUTPUTS = (SCAN,)  # DST is a scan: in a pipeline, the working scan of the stages after it


def prior_inflation(timestamps: np.ndarray, correlation_s: float) -> float:
    """2 × the localizer's correlation time over the median frame interval, at least 1."""
    if len(timestamps) < 2:
        return 1.0
    dt = float(np.median(np.diff(np.sort(timestamps))))
    return max(1.0, 2.0 * correlation_s / dt) if dt > 0 else 1.0


@dataclass(frozen=True)
class Inputs:
    """What refine-poses reads: the scan whose poses it smooths."""

    scan: Scan


def run(
    inputs: Inputs, out_dir: str | Path, config: dict, progress: Progress | None = None, *,
    strict: bool = False, force: bool = False,
) -> StageResult:  # fmt: skip
    """Refine the poses of `inputs.scan` into the scan folder `out_dir` (DST); the counts and timings of the
    run (timings_s: clouds, registration, solve, total).

    DST's manifest.json records the run: skipped when the scan and `config` are unchanged, redone when
    they changed or with `force`. An existing DST that no refine-poses run wrote needs `force`."""
    scan, dst = inputs.scan, Path(out_dir)
    if not scan.has_depth:
        raise BadInputError(
            scan.root / FRAMES_PARQUET, "refining poses needs depth images (column depth is empty)"
        )
    if dst.exists() and not force and (read_manifest(dst) or {}).get("stage") != STAGE:
        raise BadInputError(dst, "already exists (use --force to replace it)")
    if dst.absolute() == scan.root.absolute():
        raise BadInputError(dst, "is the input scan itself; choose another folder")
    artifacts = {SCAN: scan.root}
    with StageOutput(
        dst.parent, STAGE, config, inputs=[scan.root], artifacts=artifacts, force=force, folder=dst.name
    ) as st:
        if not st.up_to_date:
            st.counts, st.timings_s = _refine(scan, st.dir, config, progress or SilentProgress(), strict)
    return st.result


def _refine(
    scan: Scan, dst: Path, config: dict, progress: Progress, strict: bool
) -> tuple[dict[str, Any], dict[str, float]]:
    """Smooth the poses and write the scan folder into `dst` (a temporary folder); counts and timings."""
    t0 = time.perf_counter()
    sigma_t, sigma_r = config["pose_sigma"]
    default_cov = isotropic_pose_covariance(sigma_t, np.radians(sigma_r))
    rows, clouds, poses, covs, stamps = [], [], [], [], []
    loop = FrameLoop(scan, progress, "clouds", config["max_skipped_share"], strict=strict)
    with loop:
        for f in loop.frames(rgb=False):
            rows.append(f.index)
            clouds.append(world_cloud(scan.camera, f.depth, f.T_world_cam, config))
            poses.append(f.T_world_cam)
            covs.append(f.pose_cov if f.pose_cov is not None else default_cov)
            stamps.append(f.timestamp)
    loop.require(len(rows), need=2, problem="fewer than two usable frames")
    t1 = time.perf_counter()
    poses_a, covs_a = np.array(poses), np.array(covs)
    inflation = prior_inflation(np.array(stamps), config["prior_correlation_s"])
    priors = covs_a * inflation
    pairs = candidate_pairs(poses_a, config)
    measurements, rejected = [], Counter()
    progress.start(len(pairs), "registrations")
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="semmap-icp") as pool:
        # Open3D's ICP releases the GIL: the pairs register in parallel
        for m, why in pool.map(lambda p: measure(*p, clouds, poses_a, covs_a, config), pairs):
            if m is None:
                rejected[why] += 1
            else:
                measurements.append(m)
            progress.advance()
    progress.finish()
    t2 = time.perf_counter()
    refined, posterior = smooth(poses_a, priors, measurements)
    t3 = time.perf_counter()
    _write(scan, dst, np.array(rows), refined, posterior)
    moved = np.linalg.norm(refined[:, :3, 3] - poses_a[:, :3, 3], axis=1)
    counts = {
        "frames": len(scan),
        "refined_frames": len(rows),
        "skipped_frames": loop.skipped,
        "pairs": len(pairs),
        "registrations": len(measurements),
        **{f"rejected_{k}": rejected.get(k, 0) for k in ("fitness", "rmse", "gate")},
        "prior_inflation": round(inflation, 3),
        "moved_median_m": round(float(np.median(moved)), 4),
        "moved_max_m": round(float(moved.max()), 4),
    }
    timings = {
        "clouds": round(t1 - t0, 3),
        "registration": round(t2 - t1, 3),
        "solve": round(t3 - t2, 3),
        "total": round(time.perf_counter() - t0, 3),
    }
    return counts, timings


def _write(scan: Scan, dst: Path, rows: np.ndarray, poses: np.ndarray, covs: np.ndarray) -> None:
    """Into `dst`: the refined frames.parquet and a symlink to every other entry of the scan (module
    docstring) but its manifest (a refined scan's own)."""
    table = FRAMES.read(scan.root, ["T_world_cam"])
    T = [list(r) for r in table.column("T_world_cam").to_pylist()]
    C = table.column("pose_cov").to_pylist() if "pose_cov" in table.column_names else [None] * len(T)
    for k, row in enumerate(rows.tolist()):
        T[row] = poses[k].ravel().tolist()
        C[row] = covs[k].ravel().tolist()
    table = _replace(table, "T_world_cam", T)
    table = _replace(table, "pose_cov", C)
    for entry in scan.root.iterdir():
        if entry.name not in (FRAMES_PARQUET, MANIFEST) and not entry.name.startswith("."):
            os.symlink(entry.resolve(), dst / entry.name)
    FRAMES.write(table, dst)


def _replace(table: pa.Table, name: str, values: list) -> pa.Table:
    field = (
        table.schema.field(name) if name in table.column_names else pa.field(name, pa.list_(pa.float64(), 36))
    )
    column = pa.array(values, type=field.type)
    if name in table.column_names:
        return table.set_column(table.schema.get_field_index(name), field, column)
    return table.append_column(field, column)
