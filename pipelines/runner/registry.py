"""The stages a pipeline file can name: one entry each, mapping the name to its adapter (stages.py), its
own keys, its configuration keys and presets, and the artifact kinds it reads and writes.

The kinds are the stages' own declarations (`INPUTS`/`OUTPUTS` of the stage module, pipelines/io/inputs.py);
the run order and what each stage reads (refined detections when refine-detections is in the pipeline)
are derived from them in order.py. A new stage (places, localize, their evaluations) is one more entry
here and one adapter in stages.py.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from eval import detections as eval_detections
from eval import floorplan as eval_floorplan
from eval import objects as eval_objects
from pipelines.detections import detect_config, refine_config, refine_stage
from pipelines.detections.runners import architectures
from pipelines.floorplan import config as floorplan_config
from pipelines.floorplan import stage as floorplan_stage
from pipelines.io.config import ConfigSpec, Param
from pipelines.io.importers import IMPORTERS
from pipelines.io.inputs import DETECTIONS_INPUT, SCAN, SCAN_DETECTIONS, Input
from pipelines.io.stage import StageResult
from pipelines.objects import stage as objects_stage
from pipelines.objects.backends import BACKENDS, get_backend
from pipelines.objects.config import BACKEND_BOXES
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

    `inputs`: the artifact kinds it reads; `outputs`: the kinds it writes, into OUT/`folder` (kinds of
    the scan, pipelines/io/inputs.in_scan, into the working scan). `report`: the stage writes
    report.json, whose numbers go into the history; `headline`: its keys that reports plot. `paths`:
    options that are file paths (relative ones are taken from the pipeline file's folder).
    """

    name: str
    summary: str
    run: Callable[[RunContext, dict[str, Any], dict[str, Any]], StageResult]
    config: Callable[[Mapping[str, Any]], StageConfig]
    options: ConfigSpec = field(default_factory=dict)
    required: tuple[str, ...] = ()
    paths: tuple[str, ...] = ()
    inputs: tuple[Input, ...] = ()
    outputs: tuple[str, ...] = ()
    folder: str | None = None
    report: bool = False
    headline: tuple[str, ...] = ()


def _static(spec: ConfigSpec, presets: Mapping[str, Mapping[str, Any]] | None = None) -> Callable:
    return lambda options: StageConfig(spec, presets or {})


def _objects_config(options: Mapping[str, Any]) -> StageConfig:
    backend = get_backend(options["backend"])
    return StageConfig(backend.config, backend.presets, backend.default_preset, {"backend": backend.name})


STAGES: dict[str, StageDef] = {
    s.name: s
    for s in (
        StageDef(
            "import",
            "SOURCE (a dataset folder) → OUT/scan/, which the other stages then read",
            stages.run_import,
            lambda options: StageConfig(IMPORTERS[options["format"]].CONFIG),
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
            outputs=(SCAN,),
        ),
        StageDef(
            "detect",
            "an ONNX detector into the working scan's detections.parquet (semmap detect)",
            stages.run_detect,
            _static(detect_config.CONFIG, detect_config.PRESETS),
            options={
                "model": Param("", "the detector's ONNX file"),
                "arch": Param("", "its architecture", ("", *architectures())),
                "labels": Param("", "the model's class names file ('': the 80 COCO names)"),
            },
            required=("model", "arch"),
            paths=("model", "labels"),
            inputs=(Input(SCAN),),
            outputs=(SCAN_DETECTIONS,),
        ),
        StageDef(
            "refine-detections",
            "spatio-temporal refinement of the scan's detections → OUT/detections/",
            stages.run_refine,
            _static(refine_config.CONFIG, refine_config.PRESETS),
            inputs=refine_stage.INPUTS,
            outputs=refine_stage.OUTPUTS,
            folder=refine_stage.STAGE,
        ),
        StageDef(
            "floorplan",
            "Sigma-FP floor plan → OUT/floorplan/ (wall masks from OUT/detections when refined)",
            stages.run_floorplan,
            _static(floorplan_config.CONFIG, floorplan_config.PRESETS),
            inputs=floorplan_stage.INPUTS,
            outputs=floorplan_stage.OUTPUTS,
            folder=floorplan_stage.STAGE,
        ),
        StageDef(
            "objects",
            "object instance map of the detections (OUT/detections when refined, else the scan's) →"
            " OUT/objects/ (walls from OUT/floorplan)",
            stages.run_objects,
            _objects_config,
            options={"backend": Param(BACKEND_BOXES, "object primitive", tuple(BACKENDS))},
            inputs=objects_stage.INPUTS,
            outputs=objects_stage.OUTPUTS,
            folder=objects_stage.STAGE,
        ),
        StageDef(
            "eval-floorplan",
            "OUT/floorplan against gt/floorplan.json → OUT/eval/floorplan/",
            stages.run_eval_floorplan,
            _static({}),
            inputs=(Input(floorplan_stage.STAGE), Input(SCAN)),
            report=True,
            headline=eval_floorplan.HEADLINE_KEYS,
        ),
        StageDef(
            "eval-detections",
            "OUT/detections (or the scan's own detections) against the truth → OUT/eval/detections/",
            stages.run_eval_detections,
            _static(eval_detections.CONFIG),
            inputs=(DETECTIONS_INPUT, Input(SCAN)),
            report=True,
            headline=eval_detections.HEADLINE_KEYS,
        ),
        StageDef(
            "eval-objects",
            "OUT/objects against gt/ → OUT/eval/objects/",
            stages.run_eval_objects,
            _static(eval_objects.CONFIG),
            inputs=(Input(objects_stage.STAGE), Input(SCAN)),
            report=True,
            headline=eval_objects.HEADLINE_KEYS,
        ),
    )
}
