"""Stage adapters: each calls one stage's (or evaluation's) Python API the way its command does, with the
configuration the pipeline file resolved, and returns its StageResult.

An adapter is `(ctx, options, config) -> StageResult`; `options` are the stage's own keys of the
pipeline file (a model path, a format, a backend), `config` its resolved configuration keys. Every
adapter writes through StageOutput, so an up-to-date stage is skipped and nothing half-written stays.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import Any

from eval import detections as eval_detections
from eval import floorplan as eval_floorplan
from eval import objects as eval_objects
from eval.report import EVAL_DIR, write
from pipelines.detections import detect_stage, refine_stage
from pipelines.floorplan import stage as floorplan_stage
from pipelines.io.artifacts import StageOutput
from pipelines.io.importers import IMPORTERS
from pipelines.io.importers.common import ImportOptions, import_scan
from pipelines.io.inputs import DETECTIONS
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import StageResult
from pipelines.objects import stage as objects_stage
from pipelines.runner.context import RunContext

Options = dict[str, Any]
Config = dict[str, Any]


def run_import(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """SOURCE (a dataset folder of `options["format"]`) → OUT/scan/; OUT/import/ holds the manifest."""
    sigma = tuple(options["pose_sigma"]) or None
    record = {**options, **config}
    force = ctx.force or not ctx.scan_root.is_dir()
    with StageOutput(ctx.out, "import", record, inputs=[ctx.source], force=force) as st:
        if st.up_to_date:
            return st.result
        source = IMPORTERS[options["format"]].open_source(ctx.source, config)
        opts = ImportOptions(
            options["stride"], options["max_frames"] or None, options["link"], sigma, ctx.strict, True
        )
        st.counts.update(import_scan(source, ctx.scan_root, opts, ctx.progress))
    return st.result


def run_detect(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The ONNX detector into the working scan (as `semmap detect`); OUT/detect/ holds the manifest, whose
    input fingerprint covers the frames, images and model but not the detections it replaces."""
    root = ctx.scan_root
    model = Path(options["model"])
    labels = Path(options["labels"]) if options["labels"] else None
    inputs = [
        p for p in (root / FRAMES_PARQUET, root / "rgb", root / "depth", model, labels) if p and p.exists()
    ]
    with StageOutput(ctx.out, "detect", {**options, **config}, inputs=inputs, force=ctx.force) as st:
        if st.up_to_date:
            return st.result
        result = detect_stage.run(
            Scan.open(root), model, options["arch"], config, ctx.progress, labels=labels, strict=ctx.strict
        )
        st.counts.update(result.counts)
        st.warnings.extend(result.warnings)
    return st.result


def run_refine(ctx: RunContext, options: Options, config: Config) -> StageResult:
    scan = Scan.open(ctx.scan_root)
    return refine_stage.run(scan, ctx.out, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_floorplan(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The floor plan, its wall masks from OUT/detections when the pipeline refines them."""
    scan = Scan.open(ctx.scan_root)
    return floorplan_stage.run(
        scan, ctx.out, config, ctx.progress, detections=ctx.upstream(DETECTIONS), strict=ctx.strict,
        force=ctx.force,
    )  # fmt: skip


def run_objects(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The object map of OUT/detections when the pipeline refines them, else of the scan's own."""
    scan = Scan.open(ctx.scan_root)
    return objects_stage.run(
        scan, ctx.out, config, ctx.progress, detections=ctx.upstream(DETECTIONS), strict=ctx.strict,
        force=ctx.force,
    )  # fmt: skip


def _evaluation(ctx: RunContext, task: ModuleType, config: Config, pred: Path) -> StageResult:
    """`task.evaluate` of `pred` against the working scan, written into OUT/eval/TASK/ as a stage folder:
    redone only when the prediction, the scan or the keys changed."""
    inputs = list(dict.fromkeys([pred, ctx.scan_root]))
    with StageOutput(ctx.out, f"{EVAL_DIR}/{task.TASK}", config, inputs=inputs, force=ctx.force) as st:
        if not st.up_to_date:
            write(task.evaluate(pred, ctx.scan_root, config), st.dir)
    return st.result


def run_eval_floorplan(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """eval.floorplan of OUT/floorplan against the scan's gt/floorplan.json."""
    return _evaluation(ctx, eval_floorplan, config, ctx.out / floorplan_stage.STAGE)


def run_eval_detections(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """eval.detections of OUT/detections (when the pipeline refines) or of the scan's own detections."""
    return _evaluation(ctx, eval_detections, config, ctx.upstream(DETECTIONS) or ctx.scan_root)


def run_eval_objects(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """eval.objects of OUT/objects against the scan's gt/."""
    return _evaluation(ctx, eval_objects, config, ctx.out / objects_stage.STAGE)
