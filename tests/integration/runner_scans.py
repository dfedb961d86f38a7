"""Small synthetic scans and pipeline/batch files for the `semmap run`/`batch`/`report` tests."""

from __future__ import annotations

from pathlib import Path

from pipelines.io.config import resolve_config
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC

# 30 frames at 96×72 of the tiny two-room home: a whole pipeline runs in about two seconds.
TINY = ["frames=30", "width=96", "height=72", "gt_points_per_m2=20.0"]
# The batch tests' pipeline: the floor plan and the refined detections, each evaluated.
BATCH_PIPELINE = """name = "batch-test"
stages = ["floorplan", "eval-floorplan", "refine-detections", "eval-detections"]
"""


def synth_scan(path: Path, seed: int) -> Path:
    """A tiny synthetic scan with exact ground truth at `path`."""
    synth_stage.run(
        synth_stage.Inputs(), path, resolve_config(SPEC, PRESETS, "tiny", overrides=[*TINY, f"seed={seed}"])
    )
    return path


def write_batch(root: Path, scans: str, pipeline: str = BATCH_PIPELINE, output: str = "out") -> Path:
    """root/pipeline.toml and root/batch.toml (scans: a TOML value), output and history under root."""
    (root / "pipeline.toml").write_text(pipeline)
    batch = root / "batch.toml"
    batch.write_text(
        f'pipeline = "pipeline.toml"\nscans = {scans}\noutput = "{output}"\n'
        f'history = "{output}/history.parquet"\n'
    )
    return batch
