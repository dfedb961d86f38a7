"""`semmap refine-poses SCAN DST`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import describe, resolve_config
from pipelines.poses.refine_poses_config import CONFIG, PRESETS
from semmap_cli.options import config_options, force_option, strict_option
from semmap_cli.ui import Ui, command


@click.command(
    "refine-poses",
    help=f"""Smooth a scan's poses against its own depth into the scan folder DST.

Each frame's depth is registered (Open3D point-to-plane ICP) to the next frames and to later frames
seen from the same place; the given poses, as priors with their covariances (inflated for a
localizer's correlated error), and the registrations are fused in one sparse least-squares solve.
A localizer's few-centimetre error is averaged over the frames the registrations tie together.
DST has the refined T_world_cam and posterior pose_cov; every other file links to SCAN, and its
manifest.json records the run: a DST up to date for the same SCAN and configuration is skipped
(docs/poses.md).

\b
Keys (--set key=value):
{describe(CONFIG)}

\b
Example:
  semmap refine-poses example_data/home3 out/home3-refined
  semmap objects out/home3-refined out/home3
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("dst", type=click.Path(path_type=Path))
@config_options
@strict_option
@force_option("DST")
@command
def refine_poses(
    scan: Path,
    dst: Path,
    config_file: Path | None,
    overrides: tuple[str, ...],
    strict: bool,
    force: bool,
    ui: Ui,
) -> None:
    from pipelines.io.scan_reader import Scan
    from pipelines.poses.refine_poses_stage import Inputs, run  # Open3D's ICP loads only when it runs

    config = resolve_config(CONFIG, PRESETS, None, config_file, overrides)
    opened = Scan.open(scan)
    result = run(Inputs(opened), dst, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"refined poses of {opened.meta.name}",
        result,
        [
            ("frames", f"{c['refined_frames']} of {c['frames']} ({c['skipped_frames']} skipped)"),
            ("registrations kept / tried", f"{c['registrations']} / {c['pairs']}"),
            (
                "rejected: fitness, rmse, gate",
                f"{c['rejected_fitness']}, {c['rejected_rmse']}, {c['rejected_gate']}",
            ),
            ("prior inflation", c["prior_inflation"]),
            ("pose change median / max (m)", f"{c['moved_median_m']} / {c['moved_max_m']}"),
            ("time (s)", t["total"]),
        ],
        data={"scan": str(scan), "dst": str(dst), **c, "timings_s": t, "skipped": result.skipped},
    )
