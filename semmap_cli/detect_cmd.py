"""`semmap detect SCAN [OUT] --model PATH.onnx --arch ARCH`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.detections.detect_config import CONFIG, PRESETS
from pipelines.io.config import resolve_config
from semmap_cli.options import (
    LazyChoice,
    config_options,
    force_option,
    preset_option,
    presets_and_keys,
    strict_option,
)
from semmap_cli.ui import Ui, command


def _architectures() -> list[str]:
    from pipelines.detections.runners import architectures  # imports every runner (onnxruntime)

    return list(architectures())


@click.command(
    "detect",
    help=f"""Detect objects in every frame of SCAN with an ONNX box detector, and make
instance masks from the depth; writes detections.parquet and masks/ into SCAN, or into OUT when given.

OUT is a new scan folder: the new detections.parquet, masks/ and scan.json, and a link to every other
entry of SCAN (frames, images, gt/), so every stage reads it as it reads SCAN; --force replaces an
existing OUT. Thing rows of an earlier detections.parquet are replaced; its stuff rows (wall, floor,
ceiling masks) are kept. The model's classes map onto scan.json's labels by name (the model's labels
become the scan's when it has none); the detector and its time per frame are recorded in scan.json.
Nothing changes unless the whole run succeeds. The run is recorded in detect/ of the folder written
(SCAN or OUT): a rerun with the same model, arch, labels, configuration and frames is skipped (--force
redoes it). Models and architectures: docs/detect.md.

{presets_and_keys(PRESETS, CONFIG, "docs/detect.md")}

\b
Example:
  semmap detect example_data/home3 out/home3-yolox --arch yolox \\
      --model ../shared/data/models/yolox_nano/yolox_nano.onnx
  semmap eval detections out/home3-yolox example_data/home3
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path), required=False)
@click.option("--model", type=click.Path(path_type=Path), required=True, help="The detector's ONNX file.")
@click.option("--arch", type=LazyChoice(_architectures), required=True, help="Its architecture.")
@click.option(
    "--labels",
    "labels_file",
    type=click.Path(path_type=Path),
    help="The model's class names, one per line in output order (default: the 80 COCO names).",
)
@click.option("--batch", type=click.IntRange(min=1), help="Frames per model run (key `batch`).")
@click.option("--score-min", type=click.FloatRange(0, 1), help="Lowest score kept (key `score_min`).")
@click.option("--device", type=click.Choice(["cpu"]), help="Execution provider (key `device`).")
@preset_option(PRESETS)
@config_options
@force_option("OUT")
@strict_option
@command
def detect(
    scan: Path,
    out: Path | None,
    model: Path,
    arch: str,
    labels_file: Path | None,
    batch: int | None,
    score_min: float | None,
    device: str | None,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.detections import detect_stage  # onnxruntime loads only when detect runs
    from pipelines.io.scan_reader import Scan

    flags = {"batch": batch, "score_min": score_min, "device": device}
    config = resolve_config(CONFIG, PRESETS, preset, config_file, overrides, values=flags)
    opened = Scan.open(scan)
    inputs = detect_stage.Inputs(opened, model, arch, labels_file)
    result = detect_stage.run(inputs, out or scan, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"detections of {opened.meta.name}",
        result,
        [
            ("model", f"{model.name} ({arch})"),
            ("frames", f"{c['frames']} ({c['skipped_frames']} skipped)"),
            ("detections", c["things"]),
            ("masks from depth / box", f"{c['depth_masks']} / {c['box_masks']}"),
            ("stuff rows kept", c["stuff_kept"]),
            ("labels", f"{c['labels']} (from the {c['labels_from']})"),
            ("frames/s", c["fps"]),
            ("time (s)", t["total"]),
        ],
    )
