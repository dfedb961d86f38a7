"""`semmap validate`: check every file a stage relies on and summarize the scan.

Validation is always strict: every broken frame is a problem. Problems are listed file by file;
the summary keys are documented in docs/scan-format.md and stable.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.errors import BadInputError, BrokenFrameError
from pipelines.io.detections import NO_MASK, read_scan_detections
from pipelines.io.scan_format import FRAMES_PARQUET, GT_DIR
from pipelines.io.scan_reader import DEFAULT_MAX_SKIPPED_SHARE, Scan, skipped_share_problem, too_many_skipped

_DEPTH_SAMPLE_STRIDE = 8


@dataclass
class ValidationReport:
    summary: dict[str, Any]
    problems: list[tuple[str, str]] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        return {
            **self.summary,
            "valid": self.valid,
            "problems": [{"path": p, "problem": m} for p, m in self.problems],
        }


def validate_scan(root: str | Path, on_frame: Callable[[], None] | None = None) -> ValidationReport:
    """Check a scan folder completely; never raises for bad input, it reports it."""
    root = Path(root)
    try:
        scan = Scan.open(root)
    except BadInputError as exc:
        return ValidationReport({"path": str(root)}, [(exc.path or str(root), exc.problem)])
    report = ValidationReport(_header_summary(scan))
    _check_depth_columns(scan, report)
    _scan_frames(scan, report, on_frame)
    _check_detections(scan, report)
    _check_gt(scan, report)
    return report


def _header_summary(scan: Scan) -> dict[str, Any]:
    cam = scan.camera
    return {
        "path": str(scan.root),
        "format": scan.meta.format,
        "name": scan.meta.name,
        "source_format": scan.meta.source.get("format"),
        "frames": len(scan),
        "width": cam.width,
        "height": cam.height,
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "depth_scale": cam.depth_scale,
        "has_rgb": scan.has_rgb,
        "frames_with_rgb": sum(p is not None for p in scan.rgb_paths),
        "has_depth": scan.has_depth,
        "duration_s": float(scan.timestamps[-1] - scan.timestamps[0]),
        "pose_cov_present": scan.has_pose_cov,
        "labels": len(scan.meta.labels),
        "detections_present": scan.detections_path.is_file(),
        "gt_files": scan.gt_files,
    }


def _check_depth_columns(scan: Scan, report: ValidationReport) -> None:
    with_depth = sum(p is not None for p in scan.depth_paths)
    if 0 < with_depth < len(scan):
        report.problems.append(
            (
                str(scan.root / FRAMES_PARQUET),
                f"{with_depth} frames have depth and {len(scan) - with_depth} do not",
            )
        )


def _scan_frames(scan: Scan, report: ValidationReport, on_frame: Callable[[], None] | None) -> None:
    """Decode every frame; collect depth statistics and the trajectory of the valid ones."""
    valid_px = total_px = 0
    samples: list[np.ndarray] = []
    positions: list[np.ndarray] = []

    broken: list[BrokenFrameError] = []

    def skip(exc: BrokenFrameError) -> None:
        broken.append(exc)
        if on_frame:
            on_frame()

    for f in scan.iter_frames(on_skip=skip, max_skipped_share=None):
        positions.append(f.T_world_cam[:3, 3])
        if f.depth is not None:
            ok = f.depth > 0
            valid_px += int(ok.sum())
            total_px += ok.size
            sub = f.depth[::_DEPTH_SAMPLE_STRIDE, ::_DEPTH_SAMPLE_STRIDE]
            samples.append(sub[sub > 0])
        if on_frame:
            on_frame()
    report.problems.extend(_broken_frame_problems(scan, broken))
    pos = np.asarray(positions).reshape(-1, 3)
    depth = np.concatenate(samples) if samples else np.zeros(0)
    report.summary.update(
        frames_valid=len(positions),
        trajectory_length_m=float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        if len(pos) > 1
        else 0.0,
        depth_valid_fraction=valid_px / total_px if total_px else 0.0,
        depth_min_m=float(depth.min()) if depth.size else None,
        depth_median_m=float(np.median(depth)) if depth.size else None,
        depth_max_m=float(depth.max()) if depth.size else None,
    )


def _broken_frame_problems(scan: Scan, broken: list[BrokenFrameError]) -> list[tuple[str, str]]:
    """One problem per broken frame; or, when more are broken than a stage accepts by default (it would
    fail), the one line with the counts that the stage would print, instead of thousands."""
    share = DEFAULT_MAX_SKIPPED_SHARE
    if too_many_skipped(len(broken), len(scan), share):
        problem = skipped_share_problem(len(broken), len(scan), share, broken[0], partial=False)
        return [(str(scan.root / FRAMES_PARQUET), problem)]
    return [(exc.path or "", exc.problem) for exc in broken]


def _check_detections(scan: Scan, report: ValidationReport) -> None:
    """Read detections.parquet as the stages do (read_scan_detections: columns, types, every row's
    values and mask path), then check that every mask file is there: one missing mask is named
    itself, more are counted in one line (a lost masks/ folder is one problem, not thousands)."""
    path = scan.detections_path
    report.summary["detections"] = 0
    if not path.is_file():
        return
    try:
        dets = read_scan_detections(path, len(scan.meta.labels), scan.frame_ids, "no detections")
    except BadInputError as exc:
        report.problems.append((exc.path or str(path), exc.problem))
        return
    report.summary["detections"] = len(dets)
    with_mask = np.flatnonzero(dets.mask != NO_MASK)
    missing = [r for r in with_mask if not (scan.root / dets.mask[r]).is_file()]
    if not missing:
        return
    row = missing[0]
    where = f"row {row}, frame {dets.frame[row]}"
    if len(missing) == 1:
        report.problems.append((str(scan.root / dets.mask[row]), f"missing mask file ({path.name} {where})"))
    else:
        first = scan.root / dets.mask[row]
        problem = f"{len(missing)} of {len(with_mask)} mask files are missing; first: {where}: {first}"
        report.problems.append((str(path), problem))


def _check_gt(scan: Scan, report: ValidationReport) -> None:
    gt = scan.root / GT_DIR
    if not gt.is_dir():
        return
    for f in sorted(gt.iterdir()):
        try:
            if f.suffix == ".json":
                json.loads(f.read_text())
            elif f.suffix == ".parquet":
                pq.read_metadata(f)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, pa.ArrowException) as exc:
            report.problems.append((str(f), f"unreadable ({str(exc).splitlines()[0]})"))
