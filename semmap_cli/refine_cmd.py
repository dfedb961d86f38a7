"""`semmap refine-detections SCAN OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.detections.refine_detections_config import CONFIG, PRESETS
from pipelines.io.config import resolve_config
from semmap_cli.options import presets_and_keys, stage_options
from semmap_cli.ui import Ui, command


@click.command(
    "refine-detections",
    help=f"""Refine a scan's detections with spatio-temporal coherence into OUT/detections/.

Earlier detections are propagated into each frame by the camera motion (the homography of the plane
at the object's depth, or the rotation-only one without depth), matched with the frame's detections by
IoU, fused by a recursive Bayesian filter over the class, and objects the detector missed are
re-proposed with decaying confidence when the frame confirms them. By default (direction = "both") this
also runs backward in time and both passes are merged per frame (smoothed class beliefs, re-proposals
before an object's first detections); --preset causal is the paper's online filter alone. The output
table has the input's schema plus `track` and `source_det` (docs/refine-detections.md).

{presets_and_keys(PRESETS, CONFIG, "docs/refine-detections.md")}

\b
Example:
  semmap refine-detections example_data/home3 out/home3
  semmap eval detections out/home3 example_data/home3
  semmap refine-detections example_data/home3 out/home3-causal --preset causal
""",
)
@stage_options(PRESETS, "detections")
@command
def refine_detections(
    scan: Path,
    out: Path,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.detections import refine_detections_stage  # the refinement loads only when it runs
    from pipelines.io.inputs import DetectionsSource
    from pipelines.io.scan_reader import Scan

    config = resolve_config(CONFIG, PRESETS, preset, config_file, overrides)
    opened = Scan.open(scan)
    inputs = refine_detections_stage.Inputs(opened, DetectionsSource.of_scan(opened.root))
    result = refine_detections_stage.run(inputs, out, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"refined detections of {opened.meta.name}",
        result,
        [
            ("frames", f"{c.get('frames')} ({c.get('skipped_frames', 0)} skipped)"),
            ("propagation", "plane at object depth" if c.get("depth") else "rotation only (no depth)"),
            ("things in / out", f"{c.get('input_things')} / {c.get('output_things')}"),
            ("re-proposed", c.get("reproposed")),
            ("tracks", c.get("tracks")),
            ("refinement (ms/frame)", None if t.get("per_frame") is None else 1000 * t["per_frame"]),
            ("frames/s", c.get("fps")),
            ("time (s)", t.get("total")),
        ],
    )
