"""`semmap eval TASK PRED GT`: metric reports into PRED/eval/TASK/."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from pipelines.io.config import ConfigSpec, describe, resolve_config
from semmap_cli.options import ReferenceCommand, config_options
from semmap_cli.ui import Ui, command

if TYPE_CHECKING:
    from eval.report import Report


def _keys(spec: Callable[[], ConfigSpec]) -> dict[str, Any]:
    """ReferenceCommand arguments: the configuration keys of `spec()` (imported when the help is shown)."""
    return {"cls": ReferenceCommand, "reference": lambda: "\b\nConfiguration keys:\n" + describe(spec())}


def _floorplan_config() -> ConfigSpec:
    from eval.floorplan import CONFIG

    return CONFIG


def _detections_config() -> ConfigSpec:
    from eval.detections import CONFIG

    return CONFIG


def _objects_config() -> ConfigSpec:
    from eval.objects import CONFIG

    return CONFIG


@click.group("eval")
def eval_group() -> None:
    """Compare a stage's artifacts with a scan's ground truth; reports go to PRED/eval/TASK/.

    \b
    Example:
      semmap floorplan example_data/home3 out/home3
      semmap eval floorplan out/home3 example_data/home3 --json
      semmap eval detections example_data/home3 example_data/home3
      semmap objects example_data/home3 out/home3
      semmap eval objects out/home3 example_data/home3 --json
    """


@eval_group.command("floorplan", **_keys(_floorplan_config))
@click.argument("pred", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@config_options
@command
def eval_floorplan(
    pred: Path, gt: Path, config_file: Path | None, overrides: tuple[str, ...], ui: Ui
) -> None:
    """Score a `semmap floorplan` output (PRED: OUT or OUT/floorplan) against GT/gt/floorplan.json.

    Walls, doors and windows: Hungarian matching of vertical quads (parallel within 5°, within 0.2 m),
    precision/recall/F1 at IoU 0.25 and 0.5; rooms: IoU > 0.5, corners within 0.2 m and angles within
    5°; thickness MAE, azimuth/offset errors and the wall NEES. Writes report.json, report.md and
    overlay.png into PRED/eval/floorplan/. Metrics and report keys: docs/floorplan.md.

    \b
    Example:
      semmap floorplan example_data/home3 out/home3
      semmap eval floorplan out/home3 example_data/home3 --json
      semmap eval floorplan out/home3 example_data/home3 --set max_dist_m=0.3
    """
    from eval import floorplan

    config = resolve_config(floorplan.CONFIG, config_file=config_file, overrides=overrides)
    _write_and_show(ui, "floor plan", floorplan.evaluate(pred, gt, config))


@eval_group.command("detections", **_keys(_detections_config))
@click.argument("pred", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@config_options
@command
def eval_detections(
    pred: Path, gt: Path, config_file: Path | None, overrides: tuple[str, ...], ui: Ui
) -> None:
    """Score thing detections (PRED: a scan, for its own detections.parquet, or a refine-detections
    output OUT or OUT/detections) against GT/gt/object_visibility.parquet.

    Class-aware COCO matching at box IoU 0.5 with ignore regions for tiny or mostly hidden objects:
    precision, recall, F1 at score_min, AP@0.5 (101-point), per-class table, mean entropy of the true
    positives, label-flip rate along tracks (the truth's objects; without truth PRED's `track` column),
    time per frame. Writes report.json and report.md into PRED/eval/detections/ (OUT/eval/detections/
    for a refine output). Keys: docs/eval-detections.md.

    \b
    Example:
      semmap eval detections example_data/home3 example_data/home3
      semmap refine-detections example_data/home3 out/home3
      semmap eval detections out/home3 example_data/home3 --set score_min=0.5 --json
    """
    from eval import detections

    config = resolve_config(detections.CONFIG, config_file=config_file, overrides=overrides)
    counts = ("counts.tp", "counts.fp", "counts.fn", "counts.gt_ignored")
    _write_and_show(ui, "detection", detections.evaluate(pred, gt, config), counts)


@eval_group.command("objects", **_keys(_objects_config))
@click.argument("pred", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@config_options
@command
def eval_objects(pred: Path, gt: Path, config_file: Path | None, overrides: tuple[str, ...], ui: Ui) -> None:
    """Score an object instance map (PRED: a `semmap objects` output OUT or OUT/objects, any backend)
    against GT/gt/ (objects.parquet, instances.ply, visibility.json, changes.json).

    Box level: 3D IoU, greedy by score, class-aware precision/recall/F1 and AP at IoU 0.25 and 0.5;
    class-agnostic duplicate and fragment rates, class accuracy. Point level (ScanNet protocol): each surface
    sample of gt/instances.ply takes the box it falls in; AP@0.25, AP@0.5, AP@[0.5:0.95]. Long term
    (GT with gt/changes.json): changed objects handled, false removals. Objects outside the label set
    or barely seen are ignored. Writes report.json, report.md and top_view.png into PRED/eval/objects/.
    Keys: docs/eval-objects.md.

    \b
    Example:
      semmap objects example_data/home3 out/home3
      semmap eval objects out/home3 example_data/home3
      semmap eval objects out/home3 example_data/home3 --set min_visible_px=500 --json
    """
    from eval import objects

    config = resolve_config(objects.CONFIG, config_file=config_file, overrides=overrides)
    counts = ("counts.map", "counts.gt", "counts.gt_ignored", "counts.duplicates")
    _write_and_show(ui, "object map", objects.evaluate(pred, gt, config), counts)


@eval_group.command("places")
@click.argument("pred", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@command
def eval_places(pred: Path, gt: Path, ui: Ui) -> None:
    """Score the traces of a `semmap places simulate` output (PRED: OUT or OUT/places_sim) against the
    rooms of the simulated scan GT (GT/gt/layout.json), per pan policy: accuracy at the end of each
    place visit, mean accuracy over time, time and distance to the first correct categorization that
    stays correct. Writes report.json, report.md and timeline.png into PRED/eval/places/. No
    configuration: the simulation's keys are those of `semmap places simulate`. Keys: docs/places.md.

    \b
    Example:
      semmap places simulate example_data/home3 out/home3
      semmap eval places out/home3 example_data/home3 --json
    """
    from eval import places

    _write_and_show(ui, "place categorization", places.evaluate(pred, gt))


@eval_group.command("localize")
@click.argument("pred", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@command
def eval_localize(pred: Path, gt: Path, ui: Ui) -> None:
    """Score a `semmap localize query` output (PRED: OUT or OUT/localize) against the poses of the query
    scan GT (GT/gt/trajectory.parquet when present, else GT/frames.parquet).

    Median translation and rotation errors, recall at (1 cm, 1°), (2 cm, 2°), (5 cm, 5°), (10 cm, 10°),
    (25 cm, 2°), (50 cm, 5°), (5 m, 10°) with not-localized queries as failures, localized rate, time per
    query (median, p90) and the matcher's share. Writes report.json, report.md and cumulative_errors.png
    into PRED/eval/localize/. The thresholds are fixed: they name the report keys (docs/localize.md).

    \b
    Example:
      semmap localize build-map example_data/home3 out/home3-map --set frame_stride=8
      semmap localize query out/home3-map example_data/home3 out/home3-q \\
          --set frame_stride=16 --set frame_offset=4
      semmap eval localize out/home3-q example_data/home3 --json
    """
    from eval import localize

    _write_and_show(ui, "localization", localize.evaluate(pred, gt))


def _write_and_show(ui: Ui, what: str, report: Report, extra: tuple[str, ...] = ()) -> None:
    """Write the report into its PRED/eval/TASK/, show its headline (and `extra`) keys as a table and
    the whole report with --json."""
    from eval.report import flatten, write

    clean = write(report)
    flat = dict(flatten(clean))
    ui.table(f"{what} evaluation → {report.out}", [(k, flat.get(k)) for k in (*report.headline, *extra)])
    ui.print_json(clean)
