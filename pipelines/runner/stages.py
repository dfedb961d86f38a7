"""Stage adapters: each calls one stage's (or evaluation's) Python API the way its command does, with the
configuration the pipeline file resolved and the inputs the runner resolved, and returns its StageResult.

An adapter is `(ctx, options, config) -> StageResult`; `options` are the entry's own keys of the
pipeline file (a model path, a format, a backend), `config` its resolved configuration keys, `ctx` its
inputs and folders (context.py). Every adapter writes through StageOutput, so an up-to-date stage is
skipped and nothing half-written stays.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from eval.report import Report, write
from pipelines.detections import detect_stage, refine_detections_stage
from pipelines.floorplan import floorplan_stage
from pipelines.io.artifacts import StageOutput
from pipelines.io.importers import import_stage
from pipelines.io.importers.common import ImportOptions
from pipelines.io.inputs import DETECTIONS, SCAN, DetectionsSource
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import StageResult
from pipelines.io.tables.floorplan import STAGE_DIR as FLOORPLAN
from pipelines.io.tables.objects import STAGE_DIR as OBJECTS
from pipelines.localize import build_map_stage, query_stage
from pipelines.localize.mapdata import STAGE as LOCALIZE_MAP
from pipelines.objects import objects_stage
from pipelines.places import places_stage, plan_views_stage
from pipelines.places import simulate_stage as places_sim_stage
from pipelines.poses import refine_poses_stage as poses_stage
from pipelines.runner.context import RunContext

Options = dict[str, Any]
Config = dict[str, Any]


def run_import(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """SOURCE (a dataset folder of `options["format"]`) → scan/; import/ holds the manifest
    (import_stage.run: skipped when up to date)."""
    sigma = tuple(options["pose_sigma"]) or None
    opts = ImportOptions(options["stride"], options["max_frames"] or None, options["link"], sigma)
    return import_stage.run(
        import_stage.Inputs(ctx.source, options["format"], opts), ctx.folder, config, ctx.progress,
        strict=ctx.strict, force=ctx.force, manifest_root=ctx.root,
    )  # fmt: skip


def run_refine_poses(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The working scan with refined poses → poses/ (as `semmap refine-poses`; its manifest.json records
    the run, skipped when up to date)."""
    inputs = poses_stage.Inputs(Scan.open(ctx.scan_root))
    return poses_stage.run(inputs, ctx.folder, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_detect(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The ONNX detector into the working scan (as `semmap detect`); detect/ holds the manifest
    (detect_stage.run: skipped when up to date)."""
    labels = Path(options["labels"]) if options["labels"] else None
    scan = Scan.open(ctx.scan_root)
    inputs = detect_stage.Inputs(scan, Path(options["model"]), options["arch"], labels)
    return detect_stage.run(
        inputs, scan.root, config, ctx.progress, strict=ctx.strict, force=ctx.force, manifest_root=ctx.root
    )


def run_refine(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The working scan's detections refined → detections/ (as `semmap refine-detections`)."""
    scan = Scan.open(ctx.scan_root)
    inputs = refine_detections_stage.Inputs(scan, DetectionsSource.of_scan(scan.root))
    return refine_detections_stage.run(
        inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force
    )


def run_floorplan(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The floor plan, its wall masks from the refined detections when the pipeline refines them."""
    scan = Scan.open(ctx.scan_root)
    inputs = floorplan_stage.Inputs(scan, DetectionsSource.resolve(ctx.upstream(DETECTIONS), scan.root))
    return floorplan_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_objects(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The object map of the refined detections when the pipeline refines them, else of the scan's own
    (with the walls of OUT/floorplan when there, as `semmap objects`)."""
    scan = Scan.open(ctx.scan_root)
    source = DetectionsSource.resolve(ctx.upstream(DETECTIONS), scan.root)
    inputs = objects_stage.Inputs(scan, source, objects_stage.floorplan_in(ctx.root))
    return objects_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def _map_dir(ctx: RunContext, kind: str) -> Path:
    """The OUT that holds the folder of `kind` (places and plan-views read MAP/objects, MAP/floorplan,
    MAP/places of one MAP: that of the entry they read `kind` from)."""
    found = ctx.upstream(kind)
    return ctx.root if found is None else found.parent


def _option_path(value: str) -> Path | None:
    return Path(value) if value else None


def run_places(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The places of the objects' MAP (its floor plan's rooms, or `places`) categorized → places/."""
    inputs = places_stage.Inputs.of_map(_map_dir(ctx, OBJECTS), _option_path(options["places_file"]))
    return places_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_plan_views(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """A pan schedule along `path` (default: the working scan's poses) → plan_views/views_POLICY.parquet."""
    path_file = _option_path(options["path"]) or ctx.scan_root / FRAMES_PARQUET
    places_file = _option_path(options["places_file"])
    inputs = plan_views_stage.Inputs.of_map(_map_dir(ctx, FLOORPLAN), path_file, places_file)
    return plan_views_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_places_simulate(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """Every pan policy simulated along the working scan's true trajectory → places_sim/."""
    inputs = places_sim_stage.Inputs(Scan.open(ctx.scan_root))
    return places_sim_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_build_map(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The localization map of the working scan (with the walls of the pipeline's floor plan, when one
    is written) → localize_map/."""
    inputs = build_map_stage.Inputs(Scan.open(ctx.scan_root), ctx.upstream(FLOORPLAN))
    return build_map_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def run_localize(ctx: RunContext, options: Options, config: Config) -> StageResult:
    """The query images (`queries`, else the working scan) localized against the map → localize/."""
    queries = Scan.open(_option_path(options["queries"]) or ctx.scan_root)
    inputs = query_stage.Inputs(ctx.inputs[LOCALIZE_MAP], queries)
    return query_stage.run(inputs, ctx.root, config, ctx.progress, strict=ctx.strict, force=ctx.force)


def _evaluation(
    ctx: RunContext, options: Options, config: Config, pred: Path, report: Callable[[Path], Report]
) -> StageResult:
    """`report(gt)` written into the entry's eval folder as a stage folder: redone only when the
    prediction, the truth or the keys changed. GT: `options["gt"]`, else the working scan."""
    gt = _option_path(options["gt"]) or ctx.scan_root
    inputs = list(dict.fromkeys([pred, gt]))
    folder = str(ctx.folder.relative_to(ctx.out))
    with StageOutput(ctx.out, folder, config, inputs=inputs, force=ctx.force) as st:
        if not st.up_to_date:
            write(report(gt), st.dir)
    return st.result


def run_evaluation(
    evaluate: Callable[[Path, Path, Config], Report], ctx: RunContext, options: Options, config: Config
) -> StageResult:
    """`evaluate` of the entry's first input (the scan itself when it falls back to the scan's own
    detections) against the truth."""
    pred = next((p for k, p in ctx.inputs.items() if k != SCAN), ctx.scan_root)
    return _evaluation(ctx, options, config, pred, lambda gt: evaluate(pred, gt, config))
