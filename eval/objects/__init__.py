"""`semmap eval objects`: an object instance map against a scan's ground truth, one protocol for every
primitive (boxes now, voxels later); keys and definitions in docs/eval-objects.md.

- The map: PRED's objects.parquet rows with status `active` (and score ≥ `score_min`). Rows `removed`
  only serve the long-term false removals.
- The truth that counts: gt/objects.parquet objects in the scan's label set that were seen in at least
  `min_visible_px` pixels over the scan (gt/visibility.json, at 640×480, scaled with the image); the
  others are ignore regions: a map object matched to one is neither a true nor a false positive, and one
  nobody maps is no false negative.
- Box level: 3D IoU (pipelines/core/boxes3d.py), greedy matching by descending score (COCO). Class-aware
  for precision/recall/F1 and AP at IoU 0.25 and 0.5 (ignore regions take a prediction of any class);
  class-agnostic at IoU 0.25 for `duplicate_rate` (predictions left unmatched although they overlap an
  already matched object / predictions), `fragment_rate` (other unmatched predictions mostly inside a
  matched object: partial views) and `class_accuracy` (matched counted objects whose class the map
  names right).
- Point level (the ScanNet instance protocol): every surface sample of gt/instances.ply takes the
  prediction it falls in (`sample_instances_in_boxes` for boxes; a voxel map, PRED with voxels.parquet,
  gives its voxel's instance: `sample_instances_in_voxels`),
  masks are compared by IoU over samples, AP@0.25, AP@0.5 and AP@[0.5:0.95] per class and averaged; an
  unmatched prediction whose samples lie mostly on ignored objects is no false positive (ScanNet's rule).
- Long term (GT with gt/changes.json: a session-2 scan, PRED the map after that session): moved or removed
  objects handled (nothing left at the old place, a moved one mapped at its new place) and false removals
  (unchanged objects the map removed / unchanged objects).

Metrics that cannot be computed are None (null in report.json), never a made-up value. The package reads
artifacts only; it never imports the mapping method it judges. One job per module: model (boxes,
thresholds), loaders (PRED and GT, checked), box, point, longterm (the three levels), plot (the top
view); this one holds the configuration and `evaluate`, and re-exports what tests and benchmarks use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from eval.objects.box import agnostic_level, box_level
from eval.objects.loaders import (
    GT_FILES,
    STAGE_DIR,
    VOXELS_PARQUET,
    find_objects_table,
    load_map,
    load_truth,
    load_voxels,
)
from eval.objects.longterm import longterm
from eval.objects.model import (
    NO_INSTANCE,
    OTHER,
    POINT_IOUS,
    SAMPLE_TOL_M,
    MapObjects,
    TruthObjects,
)
from eval.objects.plot import REPORT_FIGURE, plot_top_view
from eval.objects.point import (
    mask_overlaps,
    point_level,
    sample_instances_in_boxes,
    sample_instances_in_voxels,
)
from eval.report import Report, default_out
from pipelines.core.boxes3d import iou_matrix
from pipelines.io.config import Param, resolve_config
from pipelines.io.inputs import SCAN, Input

__all__ = [
    "CONFIG",
    "HEADLINE_KEYS",
    "NO_INSTANCE",
    "POINT_IOUS",
    "SAMPLE_TOL_M",
    "TASK",
    "MapObjects",
    "TruthObjects",
    "agnostic_level",
    "box_level",
    "evaluate",
    "find_objects_table",
    "load_map",
    "load_truth",
    "load_voxels",
    "longterm",
    "mask_overlaps",
    "point_level",
    "sample_instances_in_boxes",
    "sample_instances_in_voxels",
]

TASK = "objects"
INPUTS = (Input(STAGE_DIR), Input(SCAN))  # PRED, then the scan holding gt/
CONFIG: dict[str, Param] = {
    "min_visible_px": Param(
        2000.0,
        "objects seen in fewer pixels over the whole scan (gt/visibility.json, at 640×480, scaled with "
        "the image; 2000: about five views of 20 × 20 px) are ignore regions",
    ),
    "score_min": Param(0.0, "map rows with a lower score are left out (0: every active row is the map)"),
    "point_tie": Param(
        "smallest",
        "a sample inside several boxes goes to the smallest box (then the highest score), or to the "
        "highest score (then the smallest box)",
        ("smallest", "score"),
    ),
    "stale_margin_m": Param(
        0.1, "long term: a map box grown by this much that holds a changed object's old centre keeps it there"
    ),
}
# The report keys a summary table shows (the CLI's table, the benchmark's rows); stable, documented.
HEADLINE_KEYS = (
    "box.ap_25",
    "box.ap_50",
    "box.f1_25",
    "box.f1_50",
    "duplicate_rate",
    "class_accuracy",
    "point.ap_25",
    "point.ap_50",
    "point.ap",
    "longterm.changed_handled",
    "longterm.false_removals",
)


def evaluate(pred: Path, gt_scan: Path, config: dict | None = None) -> Report:
    """The whole report of PRED's object map (a `semmap objects` output: OUT or OUT/objects) against GT
    (keys: docs/eval-objects.md), to go into OUT/eval/objects/; `config` sets keys of CONFIG (the others
    keep their defaults). Raises BadInputError naming the file when an input is missing or malformed."""
    cfg = resolve_config(CONFIG, values=config)
    truth = load_truth(gt_scan, cfg)
    path = find_objects_table(pred)
    rows = load_map(path, truth.labels)
    active = rows.select(rows.active & (rows.score >= cfg["score_min"]))
    removed = rows.select(~rows.active)
    gt = truth.objects
    named = active.label != OTHER
    iou = iou_matrix(active.tuples(), gt.tuples())
    box, per_class, outcome = box_level(active, gt, iou, named)
    match, dup, frag, agnostic = agnostic_level(active, gt, iou)
    outcome[dup & (outcome != "tp")] = "duplicate"
    outcome[frag & (outcome != "tp")] = "fragment"
    report: dict[str, Any] = {
        "box": box,
        "duplicate_rate": float(dup.mean()) if len(active) else None,
        "fragment_rate": float(frag.mean()) if len(active) else None,
        "class_accuracy": agnostic["class_accuracy"],
        "point": dict.fromkeys(("ap_25", "ap_50", "ap")),
        "longterm": None,
    }
    if truth.points is not None:
        voxels = load_voxels(path.parent / VOXELS_PARQUET)
        if voxels is None:
            sample_pred = sample_instances_in_boxes(truth.points, active, cfg["point_tie"])
        else:
            sample_pred = sample_instances_in_voxels(truth.points, *voxels, active.instance)
        report["point"], point_rows = point_level(sample_pred, truth.point_instance, active, gt, named)
        for c, row in point_rows.items():
            per_class.setdefault(c, {}).update(row)
    for c, acc in agnostic["per_class"].items():
        per_class.setdefault(c, {})["class_accuracy"] = acc
    if truth.changes is not None:
        report["longterm"] = longterm(
            active, removed, gt, truth.changes, match, truth.labels, cfg["stale_margin_m"],
            cfg["min_visible_px"] / truth.vga_scale,
        )  # fmt: skip
    report["per_class"] = per_class
    report["counts"] = {
        "pred_rows": len(rows),
        "map": len(active),
        "map_other": int((~named).sum()),
        "removed": len(removed),
        "duplicates": int(dup.sum()),
        "fragments": int(frag.sum()),
        "gt": int(gt.counted.sum()),
        "gt_ignored": int((gt.in_set & ~gt.counted).sum()),
        "gt_out_of_set": int((~gt.in_set).sum()),
        "classes": len({*gt.label[gt.counted].tolist()}),
        "gt_visibility_known": truth.visibility_known,
    }
    report["pred"] = {"path": str(path)}
    report["gt"] = str(truth.root)
    report["config"] = cfg
    folder = path.parent
    read = [path, folder / VOXELS_PARQUET, *(truth.root / f for f in GT_FILES)]
    return Report(
        task=TASK,
        metrics=report,
        headline=HEADLINE_KEYS,
        out=default_out(folder.parent if folder.name == STAGE_DIR else folder, TASK),
        tables=("per_class",),
        matches={"map": active, "removed": removed, "outcome": outcome, "truth": truth},
        figures={REPORT_FIGURE: lambda: plot_top_view(active, removed, truth, outcome)},
        notes=f"Object map `{path}` against the truth of `{truth.root}`.",
        read=tuple(p for p in read if p.is_file()),
    )
