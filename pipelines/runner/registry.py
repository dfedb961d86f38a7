"""Every stage and evaluation a pipeline file can name: its adapter (stages.py), its own keys, its
configuration keys and presets, and the artifact kinds it reads and writes.

The kinds are the stages' own declarations (`INPUTS`/`OUTPUTS` of the stage or evaluation module,
pipelines/io/inputs.py), never written here: the run order, what each entry reads and `semmap run
--list` are derived from them (order.py, pipeline_file.py). A new stage is one more entry here, one
adapter in stages.py and the declarations in its module.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from types import ModuleType
from typing import Any

from eval import detections as eval_detections
from eval import floorplan as eval_floorplan
from eval import localize as eval_localize
from eval import objects as eval_objects
from eval import places as eval_places
from eval.places import HEADLINE as PLACES_HEADLINE
from pipelines.detections import (
    detect_config,
    detect_stage,
    refine_detections_config,
    refine_detections_stage,
)
from pipelines.detections.runners import architectures
from pipelines.floorplan import floorplan_config, floorplan_stage
from pipelines.io.config import ConfigSpec, Param
from pipelines.io.importers import IMPORTERS, import_stage
from pipelines.io.inputs import Input, in_scan
from pipelines.io.stage import StageResult
from pipelines.io.tables.reports import EVAL_DIR
from pipelines.localize import build_map_stage, localize_config, query_stage
from pipelines.objects import objects_stage
from pipelines.objects.backends import BACKENDS, get_backend
from pipelines.objects.boxes.boxes_config import BACKEND_BOXES
from pipelines.places import places_config, places_stage, plan_views_stage
from pipelines.places import simulate_stage as places_sim_stage
from pipelines.poses import refine_poses_config
from pipelines.poses import refine_poses_stage as poses_stage
from pipelines.runner import stages
from pipelines.runner.context import RunContext


@dataclass(frozen=True)
class StageConfig:
    """A stage's configuration keys and presets (which may depend on its options, e.g. the backend);
    `fixed` are keys the runner sets from the options."""

    spec: ConfigSpec
    presets: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    default_preset: str | None = None
    fixed: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StageDef:
    """One stage of the registry (see the module docstring).

    `inputs`/`outputs`: the artifact kinds it reads and writes (its module's INPUTS/OUTPUTS); outputs go
    into OUT/`folder` (kinds of the scan, pipelines/io/inputs.in_scan, into the working scan: `folder`
    None). `report`: the stage writes report.json, whose numbers go into the history; `headline`: its
    keys that summaries show. `paths`: options that are file paths (relative ones are taken from the
    pipeline file's folder).
    """

    name: str
    summary: str
    run: Callable[[RunContext, dict[str, Any], dict[str, Any]], StageResult]
    config: Callable[[Mapping[str, Any]], StageConfig]
    inputs: tuple[Input, ...]
    outputs: tuple[str, ...] = ()
    folder: str | None = None
    options: ConfigSpec = field(default_factory=dict)
    required: tuple[str, ...] = ()
    paths: tuple[str, ...] = ()
    report: bool = False
    headline: tuple[str, ...] = ()

    @property
    def pickable(self) -> tuple[str, ...]:
        """The input kinds a pipeline section may point at another entry (`objects = "objects-voxels"`):
        those of stage folders (the scan's kinds are always the working scan's)."""
        return tuple(i.kind for i in self.inputs if not in_scan(i.kind))


def _static(spec: ConfigSpec, presets: Mapping[str, Mapping[str, Any]] | None = None) -> Callable:
    return lambda options: StageConfig(spec, presets or {})


def _objects_config(options: Mapping[str, Any]) -> StageConfig:
    backend = get_backend(options["backend"])
    return StageConfig(backend.config, backend.presets, backend.default_preset, {"backend": backend.name})


# every evaluation's own key: the scan whose gt/ (or poses) is the truth
GT_OPTION: ConfigSpec = {"gt": Param("", "the scan holding the truth ('': the working scan)")}


def _evaluation(
    task: str,
    module: ModuleType,
    spec: ConfigSpec,
    headline: tuple[str, ...],
    what: str | None = None,
) -> StageDef:
    """An evaluation entry: `module.INPUTS` (what it judges first, then the scan of the truth), its
    report into OUT/eval/TASK/, run by `module.evaluate` of the first input."""
    what = what or module.INPUTS[0].kind
    return StageDef(
        f"eval-{task}",
        f"{what} against the truth → {EVAL_DIR}/{task}/ (report.json, report.md)",
        partial(stages.run_evaluation, module.evaluate),
        _static(spec),
        module.INPUTS,
        folder=f"{EVAL_DIR}/{task}",
        options=GT_OPTION,
        paths=("gt",),
        report=True,
        headline=headline,
    )


# places and plan-views: (`places_file`, as `places` is the kind of the places stage's output)
PLACES_FILE = Param("", "JSON file of place polygons ('': the floor plan's rooms; --places)")
_PLACES_POLICIES = places_config.SIM_CONFIG["policies"].default

STAGES: dict[str, StageDef] = {
    s.name: s
    for s in (
        StageDef(
            "import",
            "SOURCE (a dataset folder) → scan/, the working scan of the stages after it",
            stages.run_import,
            lambda options: StageConfig(IMPORTERS[options["format"]].CONFIG),
            import_stage.INPUTS,
            import_stage.OUTPUTS,
            "scan",
            options={
                "format": Param("", "the dataset format (semmap import FORMAT)", ("", *IMPORTERS)),
                "stride": Param(1, "keep every N-th frame"),
                "max_frames": Param(0, "stop after N frames (0: all)"),
                "link": Param(False, "symlink source images that need no conversion"),
                "pose_sigma": Param(
                    [], "[m, deg] isotropic pose covariance for frames without one ([]: none)"
                ),
            },
            required=("format",),
        ),
        StageDef(
            "refine-poses",
            "poses smoothed against the scan's own depth → poses/, the working scan after it",
            stages.run_refine_poses,
            _static(refine_poses_config.CONFIG, refine_poses_config.PRESETS),
            poses_stage.INPUTS,
            poses_stage.OUTPUTS,
            "poses",
        ),
        StageDef(
            "detect",
            "an ONNX detector into the working scan's detections.parquet (semmap detect)",
            stages.run_detect,
            _static(detect_config.CONFIG, detect_config.PRESETS),
            detect_stage.INPUTS,
            detect_stage.OUTPUTS,
            options={
                "model": Param("", "the detector's ONNX file"),
                "arch": Param("", "its architecture", ("", *architectures())),
                "labels": Param("", "the model's class names file ('': the 80 COCO names)"),
            },
            required=("model", "arch"),
            paths=("model", "labels"),
        ),
        StageDef(
            "refine-detections",
            "spatio-temporal refinement of the scan's detections → detections/",
            stages.run_refine,
            _static(refine_detections_config.CONFIG, refine_detections_config.PRESETS),
            refine_detections_stage.INPUTS,
            refine_detections_stage.OUTPUTS,
            refine_detections_stage.STAGE,
        ),
        StageDef(
            "floorplan",
            "Sigma-FP floor plan → floorplan/ (wall masks from the refined detections when there)",
            stages.run_floorplan,
            _static(floorplan_config.CONFIG, floorplan_config.PRESETS),
            floorplan_stage.INPUTS,
            floorplan_stage.OUTPUTS,
            floorplan_stage.STAGE,
        ),
        StageDef(
            "objects",
            "object instance map (boxes or voxels) of the detections, refined when there → objects/",
            stages.run_objects,
            _objects_config,
            objects_stage.INPUTS,
            objects_stage.OUTPUTS,
            objects_stage.STAGE,
            options={"backend": Param(BACKEND_BOXES, "object primitive", tuple(BACKENDS))},
        ),
        StageDef(
            "places",
            "place categorization from the mapped objects (rooms of the floor plan) → places/",
            stages.run_places,
            _static(places_config.CONFIG, places_config.PRESETS),
            places_stage.INPUTS,
            places_stage.OUTPUTS,
            places_stage.STAGE,
            options={"places_file": PLACES_FILE},
            paths=("places_file",),
        ),
        StageDef(
            "plan-views",
            "a pan schedule along a robot path → plan_views/views_POLICY.parquet",
            stages.run_plan_views,
            _static(places_config.CONFIG, places_config.PRESETS),  # its key `policy` picks the policy
            plan_views_stage.INPUTS,
            plan_views_stage.OUTPUTS,
            plan_views_stage.STAGE,
            options={
                "path": Param("", "robot path table ('': the working scan's frames.parquet poses)"),
                "places_file": PLACES_FILE,
            },
            paths=("path", "places_file"),
        ),
        StageDef(
            "places-simulate",
            "every pan policy simulated through a synthetic scan's true layout → places_sim/traces.parquet",
            stages.run_places_simulate,
            _static(places_config.SIM_CONFIG, places_config.PRESETS),
            places_sim_stage.INPUTS,
            places_sim_stage.OUTPUTS,
            places_sim_stage.STAGE,
        ),
        StageDef(
            "build-map",
            "localization map of the scan (walls of the floor plan as planes) → localize_map/",
            stages.run_build_map,
            _static(localize_config.BUILD_CONFIG, localize_config.BUILD_PRESETS),
            build_map_stage.INPUTS,
            build_map_stage.OUTPUTS,
            build_map_stage.STAGE,
        ),
        StageDef(
            "localize",
            "query images (the working scan's or `queries`') localized against the map → localize/",
            stages.run_localize,
            _static(localize_config.QUERY_CONFIG, localize_config.QUERY_PRESETS),
            query_stage.INPUTS,
            query_stage.OUTPUTS,
            query_stage.STAGE,
            options={"queries": Param("", "the scan of the query images ('': the working scan)")},
            paths=("queries",),
        ),
        _evaluation("floorplan", eval_floorplan, eval_floorplan.CONFIG, eval_floorplan.HEADLINE_KEYS),
        _evaluation("detections", eval_detections, eval_detections.CONFIG, eval_detections.HEADLINE_KEYS),
        _evaluation("objects", eval_objects, eval_objects.CONFIG, eval_objects.HEADLINE_KEYS),
        _evaluation(
            "places", eval_places, {},
            tuple(f"{p}.{k}" for p in _PLACES_POLICIES for k in PLACES_HEADLINE),
            what="the pan policies' traces (places_sim)",
        ),
        _evaluation("localize", eval_localize, {}, eval_localize.HEADLINE_KEYS),
    )
}  # fmt: skip


def input_text(inp: Input) -> str:
    """How --list and docs/batch.md write an input: `kind`, `kind?` when optional, `(else FALLBACK)`."""
    fallback = f" (else {inp.fallback})" if inp.fallback else ""
    return f"{inp.kind}{'?' if inp.optional else ''}{fallback}"


def catalogue() -> list[dict[str, Any]]:
    """Every stage a pipeline can name, as `semmap run --list --json` prints it: its summary, the kinds it
    reads (optional ones marked, with their fallback) and writes, its folder and own keys."""
    return [
        {
            "stage": s.name,
            "summary": s.summary,
            "inputs": [
                {"kind": i.kind, "optional": i.optional, "fallback": i.fallback, "text": input_text(i)}
                for i in s.inputs
            ],
            "outputs": list(s.outputs),
            "folder": s.folder,
            "options": list(s.options),
            "report": s.report,
        }
        for s in STAGES.values()
    ]
