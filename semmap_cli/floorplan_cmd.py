"""`semmap floorplan SCAN OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import resolve_config
from semmap_cli.options import ReferenceCommand, detections_option, presets_and_keys, stage_options
from semmap_cli.ui import Ui, command


def _presets() -> dict:
    from pipelines.floorplan.floorplan_config import PRESETS

    return PRESETS


def _reference() -> str:
    from pipelines.floorplan.floorplan_config import CONFIG

    return presets_and_keys(_presets(), CONFIG, "docs/floorplan.md")


@click.command(
    "floorplan",
    cls=ReferenceCommand,
    reference=_reference,
    help="""Build a 3D floor plan with Sigma-FP: walls (with thickness and
uncertainty), doors, windows and rooms, into OUT/floorplan/.

Frames are streamed; robot-pose covariances (frames.parquet pose_cov) are propagated into every wall
observation. Uses the `wall` masks of detections.parquet when present (the scan's own, or with
--detections OUT/detections those of refine-detections), else geometry only.

\b
Example:
  semmap floorplan example_data/home3 out/home3
  semmap eval floorplan out/home3 example_data/home3
  semmap refine-detections example_data/home3 out/refined
  semmap floorplan example_data/home3 out/refined --detections out/refined
""",
)
@stage_options(_presets, "floorplan")
@detections_option
@command
def floorplan(
    scan: Path,
    out: Path,
    detections: Path | None,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.floorplan import CONFIG, PRESETS, Inputs, run  # Sigma-FP loads only when it runs
    from pipelines.io.inputs import DetectionsSource
    from pipelines.io.scan_reader import Scan

    config = resolve_config(CONFIG, PRESETS, preset, config_file, overrides)
    opened = Scan.open(scan)
    inputs = Inputs(opened, DetectionsSource.resolve(detections, opened.root))
    result = run(inputs, out, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"floor plan of {opened.meta.name}",
        result,
        [
            ("frames", f"{c.get('frames')} ({c.get('skipped_frames', 0)} skipped)"),
            ("walls", c.get("walls")),
            ("doors / windows", f"{c.get('doors')} / {c.get('windows')}"),
            ("rooms", c.get("rooms")),
            ("wall pixels from", "wall masks" if c.get("wall_mask") else "geometry"),
            ("floor / ceiling z (m)", f"{c.get('floor_z')} / {c.get('ceiling_z')}"),
            ("frames/s", c.get("fps")),
            ("time (s)", t.get("total")),
        ],
    )
