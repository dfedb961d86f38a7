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

Metrics that cannot be computed are None (null in report.json), never a made-up value. The module reads
artifacts only; it never imports the mapping method it judges.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d
import pyarrow as pa
from matplotlib.figure import Figure
from scipy.spatial import cKDTree

from eval.detections import average_precision, greedy_match, prf
from eval.floorplan import GT_FLOORPLAN, load_ground_truth
from eval.report import write_report
from pipelines.core.boxes3d import box_corners, box_volume, intersection_volume, iou_matrix, points_in_box
from pipelines.core.voxel_hash import pack, voxel_centres, voxel_keys
from pipelines.draw import Key, legend
from pipelines.errors import BadInputError, ConfigError
from pipelines.io.atomic import atomic_directory
from pipelines.io.config import Param
from pipelines.io.parquet import read_table
from pipelines.io.scan_reader import Scan
from pipelines.io.tables import gt as gt_files
from pipelines.io.tables import objects as map_files
from pipelines.io.tables.objects import ACTIVE, REMOVED, VOXEL_SIZE_KEY

TASK = "objects"
STAGE_DIR = map_files.STAGE_DIR  # `semmap objects SCAN OUT` writes OUT/objects/
OBJECTS_PARQUET = map_files.OBJECTS.name
OTHER = "other"
NO_INSTANCE = -1  # a sample no prediction covers
GT_OBJECTS, GT_INSTANCES = gt_files.OBJECTS.name, gt_files.INSTANCES_PLY.name
GT_VISIBILITY, GT_CHANGES = gt_files.VISIBILITY_JSON.name, gt_files.CHANGES_JSON.name
VOXELS_PARQUET = map_files.VOXELS.name  # a voxel map's voxels, next to its objects.parquet
BOX_IOUS = (0.25, 0.5)
POINT_IOUS = tuple(float(t) for t in np.round(np.arange(0.5, 0.951, 0.05), 2))  # AP@[0.5:0.95]
AGNOSTIC_IOU = 0.25  # class-agnostic matches: duplicates, class accuracy, long term
FRAGMENT_INSIDE = 0.5  # an unmatched box with this share of its volume inside a matched object: a fragment
SAMPLE_TOL_M = 1e-5  # boxes hold samples this far outside: float32 samples on a box face round both ways
VGA_AREA = 640.0 * 480.0
REPORT_FIGURE = "top_view"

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


# --- data --------------------------------------------------------------------------------------------


@dataclass
class Boxes:
    """Gravity-aligned oriented boxes (pipelines/core/boxes3d.py) with an instance id and a class each."""

    instance: np.ndarray  # (N,) int64
    label: np.ndarray  # (N,) object: class names
    centre: np.ndarray  # (N, 3) m
    size: np.ndarray  # (N, 3) m, full extents
    yaw: np.ndarray  # (N,) rad

    def __len__(self) -> int:
        return len(self.instance)

    def tuples(self) -> list[tuple]:
        """(centre, size, yaw) per box, the form of pipelines.core.boxes3d."""
        return list(zip(self.centre, self.size, self.yaw.tolist(), strict=True))

    def select(self, rows: np.ndarray):
        """The same kind of table with only `rows` (a mask or indices)."""
        return type(self)(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


@dataclass
class MapObjects(Boxes):
    """Rows of PRED's objects.parquet."""

    score: np.ndarray  # (N,) existence confidence
    active: np.ndarray  # (N,) bool: status == active


@dataclass
class TruthObjects(Boxes):
    """Rows of gt/objects.parquet and whether each counts (in the label set, seen enough)."""

    in_set: np.ndarray  # (N,) bool
    counted: np.ndarray  # (N,) bool


@dataclass
class Truth:
    """What GT holds for this evaluation."""

    root: Path
    labels: list[str]
    objects: TruthObjects
    points: np.ndarray | None  # (S, 3) surface samples of gt/instances.ply, None without it
    point_instance: np.ndarray | None  # (S,) their instance (0: not an object)
    changes: list[dict] | None  # gt/changes.json, None for a first session
    visibility_known: bool
    vga_scale: float  # GT image pixels → pixels at 640×480


@dataclass
class Evaluation:
    """A report with what it was computed from (for the top view)."""

    report: dict
    map: MapObjects  # active rows with score ≥ score_min
    removed: MapObjects
    truth: Truth
    outcome: np.ndarray  # (len(map),) str: tp, fp, ignored, unscored (IoU 0.5), duplicate, fragment


# --- matching (pure) -----------------------------------------------------------------------------------


def match_by_score(iou: np.ndarray, score: np.ndarray, ignore: np.ndarray, iou_min: float) -> np.ndarray:
    """COCO's greedy matching: predictions by descending score each take the still unmatched truth of
    highest IoU ≥ iou_min, a counted one before an ignore region. Returns the truth column per prediction
    (in the given order), −1 when none."""
    order = np.argsort(-np.asarray(score), kind="stable")
    match = np.full(len(order), -1)
    match[order] = greedy_match(np.asarray(iou)[order], np.asarray(ignore), iou_min)
    return match


def same_class(pred_label: np.ndarray, gt_label: np.ndarray, gt_counted: np.ndarray) -> np.ndarray:
    """(P, G) pairs a class-aware matching may join: the same class, or any class on an ignore region."""
    return (np.asarray(pred_label)[:, None] == np.asarray(gt_label)[None, :]) | ~np.asarray(gt_counted, bool)[
        None
    ]


def scored_ap(
    classes: list[str], label: np.ndarray, score: np.ndarray, tp: np.ndarray, fp: np.ndarray, truth: dict
) -> dict[str, float | None]:
    """COCO AP (101 points) per class: its true and false positives by score against its truth count."""
    out = {}
    for c in classes:
        rows = (label == c) & (tp | fp)
        out[c] = average_precision(score[rows], tp[rows], truth.get(c, 0))
    return out


def mean_of(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def box_level(
    pred: MapObjects, truth: TruthObjects, iou: np.ndarray, named: np.ndarray
) -> tuple[dict, dict, np.ndarray]:
    """Class-aware precision/recall/F1 and AP at each of BOX_IOUS; per-class rows; and per prediction its
    outcome at IoU 0.5 (tp, fp, ignored; `other` rows, which name no class, are `unscored`)."""
    allowed = same_class(pred.label, truth.label, truth.counted) & named[:, None]
    n_gt = _count(truth.label[truth.counted])
    classes = sorted(n_gt)
    out: dict[str, Any] = {}
    per_class: dict[str, dict] = {c: {} for c in sorted({*classes, *pred.label[named].tolist()})}
    outcome = np.full(len(pred), "unscored", dtype=object)
    for thr in BOX_IOUS:
        tag = f"{round(thr * 100)}"
        m = match_by_score(np.where(allowed, iou, 0.0), pred.score, ~truth.counted, thr)
        hit = m >= 0
        ignored = np.zeros(len(pred), bool)
        ignored[hit] = ~truth.counted[m[hit]]
        tp, fp = hit & ~ignored, named & ~hit
        ap = scored_ap(classes, pred.label, pred.score, tp, fp, n_gt)
        n_tp, n_fp = int(tp.sum()), int(fp.sum())
        n_fn = int(truth.counted.sum()) - n_tp
        s = prf(n_tp, n_fp, n_fn)
        out |= {f"ap_{tag}": mean_of(list(ap.values()))}
        out |= {f"{k}_{tag}": v for k, v in s.items()}
        out |= {f"tp_{tag}": n_tp, f"fp_{tag}": n_fp, f"fn_{tag}": n_fn, f"ignored_{tag}": int(ignored.sum())}
        out[f"iou_mean_{tag}"] = float(iou[tp, m[tp]].mean()) if n_tp else None
        for c, row in per_class.items():
            mine = pred.label == c
            c_tp = int((tp & mine).sum())
            cs = prf(c_tp, int((fp & mine).sum()), n_gt.get(c, 0) - c_tp)
            row |= {f"box_ap_{tag}": ap.get(c), f"box_f1_{tag}": cs["f1"]}
        if thr == 0.5:
            outcome[tp], outcome[fp], outcome[ignored] = "tp", "fp", "ignored"
    for c, row in per_class.items():
        row |= {"gt": n_gt.get(c, 0), "pred": int((pred.label == c).sum())}
    return out, per_class, outcome


def agnostic_level(
    pred: MapObjects, truth: TruthObjects, iou: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Class-agnostic matching at AGNOSTIC_IOU: the truth column per prediction; which predictions are
    duplicates (unmatched although they overlap a truth at ≥ AGNOSTIC_IOU: every such truth was already
    taken by a higher score) and which are fragments (other unmatched ones with ≥ FRAGMENT_INSIDE of their
    volume inside a matched truth: a partial view mapped beside the whole); and the class accuracy of
    the matched counted objects (per class too)."""
    m = match_by_score(iou, pred.score, ~truth.counted, AGNOSTIC_IOU)
    dup = (m < 0) & (iou >= AGNOSTIC_IOU).any(axis=1) if iou.size else np.zeros(len(pred), bool)
    frag = np.zeros(len(pred), bool)
    taken = np.zeros(len(truth), bool)
    taken[m[m >= 0]] = True
    boxes, gt_boxes = pred.tuples(), truth.tuples()
    for i, j in zip(*np.nonzero((iou > 0) & ((m < 0) & ~dup)[:, None] & taken[None, :]), strict=True):
        inside = intersection_volume(boxes[i], gt_boxes[j]) / max(box_volume(pred.size[i]), 1e-12)
        frag[i] |= inside >= FRAGMENT_INSIDE
    on = np.flatnonzero(m >= 0)
    on = on[truth.counted[m[on]]]
    right = pred.label[on] == truth.label[m[on]]
    per_class = {}
    for c in np.unique(truth.label[m[on]]).tolist():
        mine = truth.label[m[on]] == c
        per_class[c] = float(right[mine].mean())
    stats = {"class_accuracy": float(right.mean()) if len(on) else None, "per_class": per_class}
    return m, dup, frag, stats


# --- point level (pure) --------------------------------------------------------------------------------


def sample_instances_in_boxes(points: np.ndarray, boxes: MapObjects, tie: str = "smallest") -> np.ndarray:
    """(S,) the instance of the box each sample falls in (NO_INSTANCE outside every box).

    A sample inside several boxes goes to the smallest box, ties by the highest score (`tie="smallest"`),
    or to the highest score, ties by the smallest box (`tie="score"`); boxes hold samples up to
    SAMPLE_TOL_M outside their faces. This is the box backend's half of the point protocol; a voxel map
    gives each sample its voxel's instance instead.
    """
    points = np.asarray(points, float)
    out = np.full(len(points), NO_INSTANCE, np.int64)
    if not len(boxes) or not len(points):
        return out
    volume = np.prod(boxes.size, axis=1)
    # assign the losers first so the winner of every tie writes last
    keys = (boxes.score, -volume) if tie == "smallest" else (-volume, boxes.score)
    order = np.lexsort(keys)
    tree = cKDTree(points)
    radius = 0.5 * np.linalg.norm(boxes.size, axis=1) + 2 * SAMPLE_TOL_M
    for i in order.tolist():
        near = np.asarray(tree.query_ball_point(boxes.centre[i], radius[i]), dtype=np.int64)
        if near.size:
            grown = boxes.size[i] + 2 * SAMPLE_TOL_M
            inside = points_in_box(points[near], boxes.centre[i], grown, boxes.yaw[i])
            out[near[inside]] = boxes.instance[i]
    return out


def sample_instances_in_voxels(
    points: np.ndarray, keys: np.ndarray, instance: np.ndarray, size: float, active: np.ndarray
) -> np.ndarray:
    """(S,) the instance of the voxel each sample falls in (a voxel map's half of the point protocol).

    `keys` (V, 3) integer voxel keys (floor(p / size)) with their `instance` (−1: background or free);
    only instances in `active` count. A sample whose voxel is not in the map (the surface fell into
    the neighbouring voxel) takes the nearest mapped voxel's within one voxel edge; NO_INSTANCE else.
    """
    points = np.asarray(points, float)
    out = np.full(len(points), NO_INSTANCE, np.int64)
    if not len(keys) or not len(points):
        return out
    inst = np.where(np.isin(instance, active), instance, NO_INSTANCE).astype(np.int64)
    codes = pack(np.asarray(keys, np.int64))
    order = np.argsort(codes)
    query = pack(voxel_keys(points, size))
    at = np.minimum(np.searchsorted(codes[order], query), len(codes) - 1)
    found = codes[order][at] == query
    out[found] = inst[order][at][found]
    if (~found).any():
        dist, near = cKDTree(voxel_centres(keys, size)).query(points[~found], distance_upper_bound=size)
        ok = np.isfinite(dist)
        out[np.flatnonzero(~found)[ok]] = inst[near[ok]]
    return out


def _rows(ids: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Row of each id in `table` (unique ids), −1 where absent."""
    ids, table = np.asarray(ids, np.int64), np.asarray(table, np.int64)
    order = np.argsort(table)
    at = np.searchsorted(table[order], ids)
    at = np.minimum(at, max(len(table) - 1, 0))
    found = table[order][at] == ids if len(table) else np.zeros(len(ids), bool)
    return np.where(found, order[at] if len(table) else -1, -1)


def mask_overlaps(
    sample_pred: np.ndarray, sample_gt: np.ndarray, n_pred: int, n_gt: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, G) intersections and the (P,), (G,) mask sizes of per-sample rows (−1: none) over samples."""
    key = (np.asarray(sample_pred) + 1) * (n_gt + 1) + (np.asarray(sample_gt) + 1)
    joint = np.bincount(key, minlength=(n_pred + 1) * (n_gt + 1)).reshape(n_pred + 1, n_gt + 1)
    return joint[1:, 1:], joint[1:].sum(axis=1), joint[:, 1:].sum(axis=0)


def point_level(
    sample_pred: np.ndarray,
    sample_gt: np.ndarray,
    pred: MapObjects,
    truth: TruthObjects,
    named: np.ndarray,
) -> tuple[dict, dict]:
    """ScanNet instance AP over surface samples: `sample_pred` the predicted instance of each sample
    (NO_INSTANCE: none), `sample_gt` its true instance (0: not an object). Returns the averages and the
    per-class rows."""
    p_rows, g_rows = _rows(sample_pred, pred.instance), _rows(sample_gt, truth.instance)
    inter, p_size, g_size = mask_overlaps(p_rows, g_rows, len(pred), len(truth))
    union = p_size[:, None] + g_size[None, :] - inter
    iou = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    on_ignored = inter[:, ~truth.counted].sum(axis=1) / np.maximum(p_size, 1)
    allowed = named[:, None] & (pred.label[:, None] == truth.label[None, :]) & truth.counted[None, :]
    n_gt = _count(truth.label[truth.counted])
    classes = sorted(n_gt)
    aps: dict[float, dict[str, float | None]] = {}
    for thr in sorted({*BOX_IOUS, *POINT_IOUS}):
        m = match_by_score(np.where(allowed, iou, 0.0), pred.score, np.zeros(len(truth), bool), thr)
        tp = m >= 0
        fp = named & ~tp & ~(on_ignored > thr)
        aps[thr] = scored_ap(classes, pred.label, pred.score, tp, fp, n_gt)
    per_class = {
        c: {
            "point_ap_25": aps[0.25][c],
            "point_ap_50": aps[0.5][c],
            "point_ap": mean_of([aps[t][c] for t in POINT_IOUS]),
        }
        for c in classes
    }
    out = {
        "ap_25": mean_of(list(aps[0.25].values())),
        "ap_50": mean_of(list(aps[0.5].values())),
        "ap": mean_of([mean_of(list(aps[t].values())) for t in POINT_IOUS]) if classes else None,
        "samples": len(sample_gt),
        "samples_assigned": int((p_rows >= 0).sum()),
        "object_samples": int((np.asarray(sample_gt) > 0).sum()),
    }
    return out, per_class


# --- long term (pure) ----------------------------------------------------------------------------------


def longterm(
    active: MapObjects,
    removed: MapObjects,
    truth: TruthObjects,
    changes: list[dict],
    match: np.ndarray,
    labels: list[str],
    margin: float,
    min_seen_px: float = 0.0,
) -> dict:
    """Changed objects handled and false removals (module docstring; exact rules in docs/eval-objects.md).

    `match` is the class-agnostic matching of the active map to the truth (agnostic_level). A change
    whose old place the session saw in fewer than `min_seen_px` pixels (at 640×480; the change's
    `old_place_seen_px`, scaled to it by the caller, when changes.json has it) is unobservable: no map
    could notice it, so it is counted apart and not in the rates.
    """
    in_set = set(labels)
    free = match < 0  # active map objects that stand for no current object
    matched = np.zeros(len(truth), bool)
    matched[match[match >= 0]] = True
    row = {int(i): j for j, i in enumerate(truth.instance.tolist())}

    def stale(old_centre: list[float]) -> int:
        """Free active map objects whose box, grown by `margin`, holds the old centre."""
        c = np.asarray(old_centre, float)[None]
        return sum(
            bool(points_in_box(c, active.centre[i], active.size[i] + 2 * margin, active.yaw[i])[0])
            for i in np.flatnonzero(free)
        )

    counts = {"moved": [0, 0, 0], "removed": [0, 0, 0]}  # objects, handled, stale map objects
    unobservable = 0
    for ch in changes:
        kind = ch.get("change")
        if kind not in counts or ch.get("label") not in in_set:
            continue
        if ch.get("old_place_seen_px", np.inf) < min_seen_px:
            unobservable += 1
            continue
        n_stale = stale(ch["old_centre"])
        ok = n_stale == 0
        if kind == "moved":
            j = row.get(int(ch["instance"]))
            if j is not None and truth.counted[j]:  # seen enough at its new place: must be mapped there
                ok = ok and bool(matched[j])
        c = counts[kind]
        c[0], c[1], c[2] = c[0] + 1, c[1] + int(ok), c[2] + n_stale
    changed_ids = {int(ch["instance"]) for ch in changes if ch.get("change") in ("moved", "added")}
    unchanged = truth.counted & ~np.isin(truth.instance, list(changed_ids))
    added = truth.counted & np.isin(
        truth.instance, [int(ch["instance"]) for ch in changes if ch.get("change") == "added"]
    )
    was_mapped = np.zeros(len(truth), bool)
    if len(removed) and len(truth):
        was_mapped = (iou_matrix(removed.tuples(), truth.tuples()) >= AGNOSTIC_IOU).any(axis=0)
    falsely = unchanged & ~matched & was_mapped
    n_changed = counts["moved"][0] + counts["removed"][0]
    n_handled = counts["moved"][1] + counts["removed"][1]

    def rate(a: int, b: int) -> float | None:
        return a / b if b else None

    return {
        "changed_handled": rate(n_handled, n_changed),
        "false_removals": rate(int(falsely.sum()), int(unchanged.sum())),
        "moved_handled": rate(counts["moved"][1], counts["moved"][0]),
        "removed_handled": rate(counts["removed"][1], counts["removed"][0]),
        "added_mapped": rate(int((added & matched).sum()), int(added.sum())),
        "changed": n_changed,
        "handled": n_handled,
        "moved": counts["moved"][0],
        "handled_moved": counts["moved"][1],
        "removed": counts["removed"][0],
        "handled_removed": counts["removed"][1],
        "stale": counts["moved"][2] + counts["removed"][2],
        "unchanged": int(unchanged.sum()),
        "falsely_removed": int(falsely.sum()),
        "added": int(added.sum()),
        "unobservable": unobservable,
    }


def _count(labels: np.ndarray) -> dict[str, int]:
    names, n = np.unique(np.asarray(labels, dtype=object).astype(str), return_counts=True)
    return dict(zip(names.tolist(), n.tolist(), strict=True))


# --- inputs --------------------------------------------------------------------------------------------


def resolve(config: dict[str, Any] | None) -> dict[str, Any]:
    """CONFIG's defaults with `config` applied; unknown keys and values off their choices are ConfigErrors."""
    cfg = {k: p.default for k, p in CONFIG.items()}
    for key, value in (config or {}).items():
        if key not in CONFIG:
            raise ConfigError("config", f"unknown key {key!r} (valid keys: {', '.join(sorted(CONFIG))})")
        choices = CONFIG[key].choices
        if choices is not None and value not in choices:
            raise ConfigError(
                "config", f"{key} must be one of {', '.join(map(repr, choices))}, got {value!r}"
            )
        cfg[key] = value
    return cfg


def find_objects_table(pred: Path) -> Path:
    """PRED's objects.parquet: PRED/objects.parquet or PRED/objects/objects.parquet."""
    pred = Path(pred)
    for folder in (pred, pred / STAGE_DIR):
        if (folder / OBJECTS_PARQUET).is_file():
            return folder / OBJECTS_PARQUET
    raise BadInputError(
        pred, f"no {OBJECTS_PARQUET} here or in {STAGE_DIR}/ (expected a `semmap objects` output folder)"
    )


def _read_table(path: Path, columns: list[str], what: str) -> pa.Table:
    return read_table(path, columns, missing=f"missing ({what})", unreadable="unreadable")


_KINDS = {  # numpy dtype of a column: the Arrow value types it accepts, and their name in messages
    np.int64: (pa.types.is_integer, "integers"),
    float: (lambda t: pa.types.is_floating(t) or pa.types.is_integer(t), "numbers"),
    bool: (pa.types.is_boolean, "booleans"),
    str: (lambda t: pa.types.is_string(t) or pa.types.is_large_string(t), "strings"),
}


def _column(table: pa.Table, name: str, path: Path, dtype: type, width: int | None = None) -> np.ndarray:
    """A column as a numpy array of `dtype` (width: a list of that many values per row), or a
    BadInputError naming the column."""
    accepts, kind = _KINDS[dtype]
    arrow_type = table.schema.field(name).type
    is_list = pa.types.is_list(arrow_type) or pa.types.is_fixed_size_list(arrow_type)
    if is_list:
        arrow_type = arrow_type.value_type
    values = table.column(name).to_pylist()
    try:
        if is_list != (width is not None) or not accepts(arrow_type) or any(v is None for v in values):
            raise ValueError
        arr = np.array(values, dtype=dtype)
        if width is not None and arr.shape != (len(values), width):
            raise ValueError
    except (ValueError, TypeError):
        each = f" ({width} per row)" if width else ""
        raise BadInputError(path, f"column {name} must hold {kind}{each}, without nulls") from None
    if dtype is float and not np.isfinite(arr).all():
        raise BadInputError(path, f"column {name} has NaN or infinite values")
    return arr.reshape(len(values), width) if width else arr


def _boxes(table: pa.Table, path: Path) -> dict[str, np.ndarray]:
    """instance, label, centre, size, yaw of a table of boxes, checked."""
    cols = {
        "instance": _column(table, "instance", path, np.int64),
        "label": _column(table, "label", path, str).astype(object),
        "centre": _column(table, "centre", path, float, 3),
        "size": _column(table, "size", path, float, 3),
        "yaw": _column(table, "yaw", path, float),
    }
    if len(np.unique(cols["instance"])) != len(cols["instance"]):
        raise BadInputError(path, "duplicate instance ids")
    if (cols["size"] < 0).any():
        raise BadInputError(path, "box sizes must not be negative")
    return cols


def load_map(path: Path, labels: list[str]) -> MapObjects:
    """Every row of an objects.parquet (schema: pipelines/io/tables/objects.py)."""
    table = _read_table(path, ["instance", "label", "score", "centre", "size", "yaw", "status"], "PRED")
    cols = _boxes(table, path)
    status = _column(table, "status", path, str)
    bad = sorted(set(status.tolist()) - {ACTIVE, REMOVED})
    if bad:
        raise BadInputError(path, f"status must be {ACTIVE} or {REMOVED}, got {bad[0]!r}")
    unknown = sorted(set(cols["label"].tolist()) - {*labels, OTHER})
    if unknown:
        raise BadInputError(path, f"label {unknown[0]!r} is neither in GT's label set nor {OTHER!r}")
    return MapObjects(**cols, score=_column(table, "score", path, float), active=status == ACTIVE)


def load_voxels(path: Path) -> tuple[np.ndarray, np.ndarray, float] | None:
    """keys, instance and voxel size of a voxel map's voxels.parquet (None when PRED has none)."""
    if not path.is_file():
        return None
    table = _read_table(path, ["key", "instance"], "PRED's voxels")
    size = (table.schema.metadata or {}).get(VOXEL_SIZE_KEY)
    try:
        edge = float(size)
    except (TypeError, ValueError):
        raise BadInputError(
            path, f"schema metadata {VOXEL_SIZE_KEY.decode()} missing or not a number"
        ) from None
    if not edge > 0:
        raise BadInputError(path, f"{VOXEL_SIZE_KEY.decode()} must be positive, got {edge}")
    return _column(table, "key", path, np.int64, 3), _column(table, "instance", path, np.int64), edge


def _visible_px(root: Path, instance: np.ndarray, scale: float) -> np.ndarray | None:
    """Pixels each object was seen in over the scan, at 640×480 (None without gt/visibility.json)."""
    path = root / GT_VISIBILITY
    if not path.is_file():
        return None
    try:
        seen = json.loads(path.read_text())["objects"]
        px = np.array([float(seen.get(str(int(i)), 0)) for i in instance])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise BadInputError(path, f"not a visibility file with object pixel counts ({exc})") from None
    return px * scale


def _samples(root: Path) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Surface samples of gt/instances.ply and their instance ids (None, None without the file)."""
    path = root / GT_INSTANCES
    if not path.is_file():
        return None, None
    try:
        with path.open("rb") as f:
            magic = f.read(4)
    except OSError as exc:
        raise BadInputError(path, f"unreadable ({exc.strerror})") from None
    cloud = None
    if magic == b"ply\n":  # Open3D's reader prints to the terminal on a foreign file: check first
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            cloud = o3d.t.io.read_point_cloud(str(path))
    if cloud is None or "positions" not in cloud.point or "instance" not in cloud.point:
        raise BadInputError(path, "unreadable, or its vertices have no `instance` property")
    points = cloud.point["positions"].numpy().astype(float)
    return points, cloud.point["instance"].numpy().reshape(-1).astype(np.int64)


def _changes(root: Path) -> list[dict] | None:
    path = root / GT_CHANGES
    if not path.is_file():
        return None
    try:
        changes = json.loads(path.read_text())
        for ch in changes:
            int(ch["instance"])
            if ch["change"] in ("moved", "removed") and len(ch["old_centre"]) != 3:
                raise ValueError("old_centre must have 3 values")
            float(ch.get("old_place_seen_px", 0))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(path, f"not a list of object changes ({type(exc).__name__}: {exc})") from None
    return changes


def load_truth(gt_scan: Path, config: dict[str, Any]) -> Truth:
    """GT's objects (which count), surface samples and changes."""
    scan = Scan.open(gt_scan)
    path = scan.root / GT_OBJECTS
    table = _read_table(path, ["instance", "label", "in_label_set", "centre", "size", "yaw"], "GT needs it")
    cols = _boxes(table, path)
    in_set = _column(table, "in_label_set", path, bool) & np.isin(cols["label"], scan.meta.labels)
    scale = VGA_AREA / (scan.camera.width * scan.camera.height)
    visible = _visible_px(scan.root, cols["instance"], scale)
    counted = in_set if visible is None else in_set & (visible >= config["min_visible_px"])
    points, point_instance = _samples(scan.root)
    return Truth(
        root=scan.root,
        labels=list(scan.meta.labels),
        objects=TruthObjects(**cols, in_set=in_set, counted=counted),
        points=points,
        point_instance=point_instance,
        changes=_changes(scan.root),
        visibility_known=visible is not None,
        vga_scale=scale,
    )


# --- the report ----------------------------------------------------------------------------------------


def run(pred: Path, gt_scan: Path, config: dict | None = None) -> Evaluation:
    """Evaluate PRED (a `semmap objects` output: OUT or OUT/objects) against GT; see evaluate()."""
    cfg = resolve(config)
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
    return Evaluation(report, active, removed, truth, outcome)


def evaluate(pred: Path, gt_scan: Path, config: dict | None = None) -> dict:
    """The whole report of PRED's object map against GT (keys: docs/eval-objects.md); `config` overrides
    CONFIG's defaults. Raises BadInputError naming the file when an input is missing or malformed."""
    return run(pred, gt_scan, config).report


def report_dir(report: dict) -> Path:
    """PRED/eval/objects/, PRED the folder holding objects/ (or objects.parquet outside such a folder)."""
    folder = Path(report["pred"]["path"]).parent
    return (folder.parent if folder.name == STAGE_DIR else folder) / "eval" / TASK


def write(ev: Evaluation) -> dict:
    """Write report.json, report.md (with the per-class table) and top_view.png, all or nothing; returns
    the report as written (non-finite numbers as None)."""
    fig = plot_top_view(ev)
    notes = f"Object map `{ev.report['pred']['path']}` against the truth of `{ev.report['gt']}`."
    with atomic_directory(report_dir(ev.report), overwrite=True) as tmp:
        return write_report(tmp, TASK, ev.report, {REPORT_FIGURE: fig}, notes=notes, tables=("per_class",))


# --- top view ------------------------------------------------------------------------------------------

OUTCOME_COLOURS = {
    "tp": "#2ca02c",
    "fp": "#d62728",
    "duplicate": "#ff7f0e",
    "fragment": "#bcbd22",
    "ignored": "#1f77b4",
    "unscored": "#9467bd",
}


def _outline(ax, centre: np.ndarray, size: np.ndarray, yaw: float, **style) -> None:
    xy = box_corners(centre, size, yaw)[[0, 1, 2, 3, 0], :2]
    ax.plot(xy[:, 0], xy[:, 1], **style)


def plot_top_view(ev: Evaluation) -> Figure:
    """Predicted boxes (coloured by outcome at IoU 0.5) over the truth (grey; ignore regions dotted),
    the map's removed objects dashed, changed objects' old centres as crosses, and the floor plan's walls
    when GT has gt/floorplan.json."""
    fig = Figure(figsize=(9, 8))
    ax = fig.add_subplot()
    walls = (ev.truth.root / GT_FLOORPLAN).is_file()
    if walls:
        for w in load_ground_truth(ev.truth.root).walls:
            ax.plot(*np.stack([w.start, w.end]).T, color="#666666", lw=max(w.thickness * 20, 1.0), zorder=1)
    gt = ev.truth.objects
    for i in range(len(gt)):
        xy = box_corners(gt.centre[i], gt.size[i], gt.yaw[i])[:4, :2]
        if gt.counted[i]:
            ax.fill(*xy.T, facecolor="#dddddd", edgecolor="#999999", lw=1.5, zorder=2)
        else:
            _outline(ax, gt.centre[i], gt.size[i], gt.yaw[i], color="#aaaaaa", lw=1.0, ls=":", zorder=2)
    for i in range(len(ev.removed)):
        r = ev.removed
        _outline(ax, r.centre[i], r.size[i], r.yaw[i], color="black", lw=0.8, ls="--", zorder=3)
    for i in range(len(ev.map)):
        m = ev.map
        _outline(ax, m.centre[i], m.size[i], m.yaw[i], color=OUTCOME_COLOURS[ev.outcome[i]], lw=1.3, zorder=4)
    for ch in ev.truth.changes or []:
        if ch.get("old_centre") is not None:
            ax.plot(*ch["old_centre"][:2], marker="x", color="black", ms=6, zorder=5)
    keys = [Key(k, "line", {"color": c, "lw": 1.3}) for k, c in OUTCOME_COLOURS.items()]
    keys += [
        Key("truth", "patch", {"fc": "#dddddd", "ec": "#999999", "lw": 1.5}),
        Key("ignored truth", "line", {"color": "#aaaaaa", "ls": ":"}),
        Key("removed from the map", "line", {"color": "black", "ls": "--", "lw": 0.8}),
        Key("old centre of a changed object", "marker", {"marker": "x", "color": "black", "ms": 6}),
    ]
    if walls:
        keys.append(Key("wall (truth)", "line", {"color": "#666666", "lw": 3}))  # fmt: skip
    legend(ax, keys, title="map box: outcome")
    ax.set_aspect("equal")
    ax.set_title("object map (colour, outcome at IoU 0.5) over ground truth (grey)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig
