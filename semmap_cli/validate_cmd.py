"""`semmap validate SCAN`."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from semmap_cli.ui import Ui, command


@click.command("validate")
@click.argument("scan", type=click.Path(path_type=Path))
@command
def validate(scan: Path, ui: Ui) -> None:
    """Check a scan folder file by file and summarize it (always strict).

    Exits 0 when the scan is valid, 2 when any file is wrong (each problem on its own line).

    \b
    Example:
      semmap validate example_data/home3 --json
    """
    from pipelines.io.validate import validate_scan

    progress = ui.progress()
    progress.start(None, f"validating {scan}")
    report = validate_scan(scan, on_frame=progress.advance)
    progress.finish()
    s = report.summary
    ui.table(
        f"scan {s.get('name', scan)}",
        [
            ("frames", f"{s.get('frames', 0)} ({s.get('frames_valid', 0)} valid)"),
            ("resolution", f"{s.get('width', '?')}×{s.get('height', '?')}"),
            ("focal (fx, fy)", f"{s.get('fx', 0):.1f}, {s.get('fy', 0):.1f}" if "fx" in s else None),
            ("source", s.get("source_format")),
            ("frames with images", s.get("frames_with_rgb")),
            ("depth range (m)", _depth_range(s)),
            ("depth valid fraction", s.get("depth_valid_fraction")),
            ("trajectory length (m)", s.get("trajectory_length_m")),
            ("duration (s)", s.get("duration_s")),
            ("pose covariance", _yes(s.get("pose_cov_present"))),
            ("detections", s.get("detections", 0) if s.get("detections_present") else "none"),
            ("ground truth", s.get("gt_files") or "none"),
        ],
    )
    ui.print_json(report.to_json())
    if not report.valid:
        for path, problem in report.problems:
            ui.error(f"{path}: {problem}")
        sys.exit(2)


def _depth_range(s: dict) -> str | None:
    if s.get("depth_min_m") is None:
        return None
    return f"{s['depth_min_m']:.2f} – {s['depth_max_m']:.2f} (median {s['depth_median_m']:.2f})"


def _yes(v: object) -> str:
    return "yes" if v else "no"
