"""`semmap eval detections`: per-frame thing detections against the truth of a scan (docs/eval-detections.md).

- Ground truth: the object views of gt/object_visibility.parquet (the box of each object's visible pixels
  per frame) whose class (gt/objects.parquet `label`) is in the scan's label set. Views too small
  (`min_visible_area_px` at 640×480, scaled with the image) or too hidden (`min_visible_fraction`) are
  ignore regions (COCO crowd / area-range style): a detection matched to one is neither a true nor a
  false positive, and an unmatched one is no false negative. Objects outside the label set are no
  truth: a detection on them is a false positive (what the label set cannot name must not be named).
- Matching (COCO): per frame and class, detections by descending score take the unmatched truth of
  highest box IoU ≥ `iou_min`, a regular view before an ignore region. Detections whose argmax is
  `other` name no class of the set and are not scored.
- Precision, recall, F1 at `score_min`; AP@0.5 with COCO's 101-point interpolation over all scores,
  averaged over the classes present in the truth; a per-class table.
- `mean_entropy`: mean entropy (nats, over the K+1 probabilities) of the true positives' class
  distributions (pipelines.core.categorical.entropy, the same one the refinement filters with).
- `label_flip_rate`: label changes / consecutive pairs along tracks. With truth a track is an object:
  the argmax labels of the detections matched to it (class-agnostic, IoU ≥ `iou_min`) frame by frame,
  so a flip to a wrong label counts. Without truth, the PRED's `track` column. For a refine output,
  `label_flip_rate_source` takes the input scan's labels (via `source_det`) along the same tracks.
- `time_per_frame_s`: the refine manifest's `timings_s.per_frame`, or scan.json `detections.time_per_frame_s`.
- Per-item matches (matches.parquet, `match_rows`): each scored detection that names a class — `tp` or
  `ignored` with its truth view and box IoU, `fp` without — and each regular truth view no true positive
  took (`fn`); its rows are the report's TP, FP and FN counts.

Metrics that cannot be computed are None (null in report.json), never a made-up value (eval/metrics.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from eval.metrics import average_precision, greedy_match, mean_entropy, prf
from eval.report import Report, default_out
from pipelines.core.boxes2d import box_iou, paired_box_iou
from pipelines.errors import BadInputError
from pipelines.io.artifacts import MANIFEST, read_manifest
from pipelines.io.config import Param, resolve_config
from pipelines.io.detections import NO_TRACK, THING, Detections, read_detections
from pipelines.io.inputs import DETECTIONS_INPUT, SCAN, Input
from pipelines.io.parquet import read_table
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET, SCAN_JSON
from pipelines.io.scan_reader import Scan
from pipelines.io.tables import gt as gt_files
from pipelines.io.tables.reports import MATCHES
from pipelines.io.tables.scan import REFINE_DIR

TASK = "detections"
INPUTS = (DETECTIONS_INPUT, Input(SCAN))  # PRED (refined, else the scan's own), then the scan holding gt/
OBJECT_VISIBILITY, OBJECTS = gt_files.OBJECT_VISIBILITY.name, gt_files.OBJECTS.name
VGA_AREA = 640.0 * 480.0

CONFIG: dict[str, Param] = {
    "score_min": Param(
        0.3, "detections below this score are dropped for precision, recall, F1, entropy and flips"
    ),
    "iou_min": Param(0.5, "box IoU of a match (COCO AP@0.5)"),
    "min_visible_area_px": Param(
        100.0, "object views with fewer visible pixels (at 640×480, scaled with the image) are ignored"
    ),
    "min_visible_fraction": Param(0.2, "object views with a smaller visible fraction are ignored"),
}
# The report keys a summary table shows (the CLI's table, the benchmark's rows); stable, documented.
HEADLINE_KEYS = (
    "precision",
    "recall",
    "f1",
    "ap_50",
    "mean_entropy",
    "label_flip_rate",
    "label_flip_rate_source",
    "time_per_frame_s",
)


# --- metrics (pure) ------------------------------------------------------------------------------------


def _groups(keys: np.ndarray) -> dict[int, np.ndarray]:
    """Row indices per distinct key, rows in table order."""
    if not len(keys):
        return {}
    order = np.argsort(keys, kind="stable")
    uniq, starts = np.unique(keys[order], return_index=True)
    return {int(k): rows for k, rows in zip(uniq, np.split(order, starts[1:]), strict=True)}


def match_all(
    det_key: np.ndarray,
    det_score: np.ndarray,
    det_box: np.ndarray,
    gt_key: np.ndarray,
    gt_box: np.ndarray,
    gt_ignore: np.ndarray,
    iou_min: float,
) -> np.ndarray:
    """For every detection the truth row it matches (−1 none), matching only rows of equal key.

    The key is (frame, class) for class-aware matching, the frame alone for class-agnostic matching.
    """
    match = np.full(len(det_key), -1)
    truth = _groups(np.asarray(gt_key))
    for key, rows in _groups(np.asarray(det_key)).items():
        cols = truth.get(key)
        if cols is None:
            continue
        rows = rows[np.argsort(-det_score[rows], kind="stable")]
        m = greedy_match(box_iou(det_box[rows], gt_box[cols]), gt_ignore[cols], iou_min)
        match[rows[m >= 0]] = cols[m[m >= 0]]
    return match


def label_flips(track: np.ndarray, frame: np.ndarray, label: np.ndarray) -> dict[str, Any]:
    """Label changes between consecutive observations (ordered by frame) of each track, and their rate."""
    track, frame, label = np.asarray(track), np.asarray(frame), np.asarray(label)
    order = np.lexsort((frame, track))
    t, lab = track[order], label[order]
    same = t[1:] == t[:-1]
    pairs, flips = int(same.sum()), int((same & (lab[1:] != lab[:-1])).sum())
    return {
        "tracks": len(np.unique(track)),
        "pairs": pairs,
        "flips": flips,
        "rate": flips / pairs if pairs else None,
    }


# --- inputs --------------------------------------------------------------------------------------------


@dataclass
class Truth:
    """Object views of the truth, one row per (frame, visible object)."""

    frame: np.ndarray  # (G,) int
    instance: np.ndarray  # (G,) int
    label_index: np.ndarray  # (G,) int: index in the label set, −1 outside it
    box: np.ndarray  # (G, 4) float: box of the visible pixels, pixel edges
    ignore: np.ndarray  # (G,) bool: too small or too hidden to count


@dataclass
class Prediction:
    """The detections under evaluation and what is known about where they came from."""

    kind: str  # "scan" or "refine"
    path: Path  # its detections.parquet
    dets: Detections  # thing rows only
    time_per_frame_s: float | None
    source: Detections | None = None  # refine output: the input scan's detections (thing and stuff)
    source_scan: Path | None = None  # and that scan


def _number(record: Any, key: str) -> float | None:
    """record[key] when it is a number (a timing that may be absent), else None."""
    value = record.get(key) if isinstance(record, dict) else None
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _things(path: Path, n_labels: int) -> Detections:
    dets = read_detections(path, n_labels=n_labels)
    return dets.select(dets.kind == THING)


def _input_scan(manifest: dict[str, Any]) -> Path | None:
    """The scan a refine output was made from: the first manifest input holding scan.json."""
    for p in manifest.get("inputs", []):
        if (Path(p) / SCAN_JSON).is_file():
            return Path(p)
    return None


def _check_same_scan(pred_scan: Scan, truth: Scan) -> None:
    """A PRED scan must be of the same camera size and label set as the truth, or boxes mean nothing."""
    path = pred_scan.root / SCAN_JSON
    a, b = pred_scan.camera, truth.camera
    if (a.width, a.height) != (b.width, b.height):
        raise BadInputError(path, f"images are {a.width}×{a.height}, GT {truth.root}'s {b.width}×{b.height}")
    if pred_scan.meta.labels != truth.meta.labels:
        diff = sorted(set(pred_scan.meta.labels) ^ set(truth.meta.labels))[:3]
        raise BadInputError(
            path,
            f"label set differs from GT {truth.root / SCAN_JSON} ({len(pred_scan.meta.labels)} vs "
            f"{len(truth.meta.labels)} labels{', e.g. ' + ', '.join(diff) if diff else ', other order'})",
        )


def load_prediction(pred: Path, truth: Scan) -> Prediction:
    """PRED: a scan (its own detections.parquet) or a refine output (OUT/detections/ or OUT)."""
    pred = Path(pred)
    k = len(truth.meta.labels)
    if (pred / SCAN_JSON).is_file():
        scan = Scan.open(pred)
        _check_same_scan(scan, truth)
        path = pred / DETECTIONS_PARQUET
        if not path.is_file():
            raise BadInputError(path, "missing (the scan has no detections: run `semmap detect` first)")
        timing = _number(scan.meta.detections, "time_per_frame_s")
        return Prediction("scan", path, _things(path, k), timing)
    folder = pred if (pred / DETECTIONS_PARQUET).is_file() else pred / REFINE_DIR
    path = folder / DETECTIONS_PARQUET
    if not path.is_file():
        raise BadInputError(
            pred,
            "neither a scan (no scan.json) nor a refine-detections output (no detections/detections.parquet)",
        )
    manifest = read_manifest(folder)
    if manifest is None:
        raise BadInputError(
            folder / MANIFEST, "missing or unreadable (not a finished refine-detections output)"
        )
    source = None
    scan_root = _input_scan(manifest)
    if scan_root is not None:
        scan = Scan.open(scan_root)
        _check_same_scan(scan, truth)
        source = read_detections(scan_root / DETECTIONS_PARQUET, n_labels=k)
    timing = _number(manifest.get("timings_s"), "per_frame")
    return Prediction("refine", path, _things(path, k), timing, source, scan_root)


def _read_table(path: Path, columns: list[str]) -> pa.Table:
    table = read_table(path, missing="missing (the ground-truth scan needs it)", unreadable="unreadable")
    missing = [c for c in columns if c not in table.column_names]
    if missing:
        hint = " (made by an older `semmap synth`: generate the scan again)" if "box" in missing else ""
        raise BadInputError(path, f"missing columns: {', '.join(missing)}{hint}")
    return table.select(columns)


def load_truth(truth: Scan, config: dict[str, Any]) -> Truth | None:
    """The object views of GT/gt/object_visibility.parquet, or None when the scan has no detection truth."""
    vis_path = truth.root / OBJECT_VISIBILITY
    if not vis_path.is_file():
        return None
    vis = _read_table(vis_path, ["frame", "instance", "visible_area", "visible_fraction", "box"])
    objects = _read_table(truth.root / OBJECTS, ["instance", "label"]).to_pydict()
    names = dict(zip(objects["instance"], objects["label"], strict=True))
    index = {name: i for i, name in enumerate(truth.meta.labels)}
    instance = vis.column("instance").to_numpy()
    unknown = sorted(set(instance.tolist()) - set(names))
    if unknown:
        raise BadInputError(vis_path, f"instances {unknown[:5]} are not in {truth.root / OBJECTS}")
    try:
        area = vis.column("visible_area").to_numpy().astype(float)
        fraction = vis.column("visible_fraction").to_numpy().astype(float)
        box = vis.column("box").combine_chunks().flatten().to_numpy().astype(float).reshape(-1, 4)
        frame = vis.column("frame").to_numpy().astype(np.int64)
    except (ValueError, TypeError, pa.ArrowException):
        raise BadInputError(
            vis_path, "frame, visible_area, visible_fraction must be numbers, box 4 of them"
        ) from None
    if len(box) != len(frame):
        raise BadInputError(vis_path, "every box must have 4 values")
    min_area = config["min_visible_area_px"] * truth.camera.width * truth.camera.height / VGA_AREA
    return Truth(
        frame=frame,
        instance=instance.astype(np.int64),
        label_index=np.array([index.get(names[i], -1) for i in instance.tolist()], np.int64),
        box=box,
        ignore=(area < min_area) | (fraction < config["min_visible_fraction"]),
    )


def _check_frames(pred: Prediction, truth: Scan) -> None:
    extra = np.setdiff1d(pred.dets.frame, truth.frame_ids)
    if extra.size:
        raise BadInputError(
            pred.path, f"frames {extra[:5].tolist()} are not in GT {truth.root / FRAMES_PARQUET}"
        )


# --- the report ----------------------------------------------------------------------------------------


def match_rows(
    dets: Detections,
    truth: Truth,
    labels: list[str],
    hit: np.ndarray,
    outcome: dict[str, np.ndarray],
    regular: np.ndarray,
) -> pa.Table:
    """The per-item matches (reports.MATCHES): the detections of each `outcome` mask (tp, ignored, fp),
    with the truth row `hit` gives (−1 none) and the pair's box IoU, then the regular truth views that no
    true positive took (fn); `element` is the class, `pred` the detection's `det`, `truth` the instance."""
    rows = np.concatenate([np.flatnonzero(m) for m in outcome.values()]).astype(np.int64)
    kind = np.concatenate([np.full(int(m.sum()), k, object) for k, m in outcome.items()])
    took = hit[rows]
    paired = np.flatnonzero(took >= 0)
    iou = paired_box_iou(dets.box[rows[paired]], truth.box[took[paired]])
    pair_truth, pair_iou = [None] * len(rows), [None] * len(rows)
    for k, j, v in zip(paired.tolist(), took[paired].tolist(), iou.tolist(), strict=True):
        pair_truth[k], pair_iou[k] = int(truth.instance[j]), v
    missed = regular.copy()
    missed[hit[outcome["tp"]]] = False
    miss = np.flatnonzero(missed)
    names = np.asarray(labels, object)
    none = [None] * len(miss)
    return MATCHES.table({
        "element": [*names[dets.label_index[rows]], *names[truth.label_index[miss]]],
        "frame": [*dets.frame[rows].tolist(), *truth.frame[miss].tolist()],
        "pred": [*dets.det[rows].tolist(), *none],
        "truth": [*pair_truth, *truth.instance[miss].tolist()],
        "score": [*dets.score[rows].astype(float).tolist(), *none],
        "iou": [*pair_iou, *none],
        "distance_m": [None] * (len(rows) + len(miss)),
        "outcome": [*kind, *["fn"] * len(miss)],
    })  # fmt: skip


def score(dets: Detections, truth: Truth | None, labels: list[str], config: dict[str, Any]) -> dict:
    """The truth-based metrics of thing detections: all None (and no per-class rows, no `matches`)
    without truth; `matches` is the per-item table (match_rows)."""
    k = len(labels)
    scored = dets.score >= config["score_min"]
    named = (dets.label_index >= 0) & (dets.label_index < k)  # `other` names no class of the set
    report: dict[str, Any] = dict.fromkeys(("precision", "recall", "f1", "ap_50", "mean_entropy"))
    report["per_class"] = {}
    report["counts"] = {}
    report["truth_flips"] = None
    report["matches"] = None
    if truth is None:
        return report
    inset = truth.label_index >= 0
    regular = inset & ~truth.ignore
    # class-aware matching of the detections that name a class against the in-set views
    det_rows, gt_rows = np.flatnonzero(named), np.flatnonzero(inset)
    local = match_all(
        dets.frame[det_rows].astype(np.int64) * (k + 1) + dets.label_index[det_rows],
        dets.score[det_rows],
        dets.box[det_rows],
        truth.frame[gt_rows] * (k + 1) + truth.label_index[gt_rows],
        truth.box[gt_rows],
        truth.ignore[gt_rows],
        config["iou_min"],
    )
    hit = np.full(len(dets), -1)
    hit[det_rows[local >= 0]] = gt_rows[local[local >= 0]]
    ignored = np.zeros(len(dets), bool)
    ignored[hit >= 0] = truth.ignore[hit[hit >= 0]]
    tp = (hit >= 0) & ~ignored
    fp = named & (hit < 0)
    per_class, aps = {}, []
    classes = np.union1d(truth.label_index[regular], dets.label_index[named & scored])
    for c in classes.astype(int).tolist():
        n_gt = int((regular & (truth.label_index == c)).sum())
        mine = named & (dets.label_index == c)
        n_tp, n_fp = int((tp & scored & mine).sum()), int((fp & scored & mine).sum())
        counted = mine & ~ignored
        ap = average_precision(dets.score[counted], tp[counted], n_gt)
        if ap is not None:
            aps.append(ap)
        per_class[labels[c]] = {"gt": n_gt, "tp": n_tp, "fp": n_fp, "fn": n_gt - n_tp}
        per_class[labels[c]].update({**prf(n_tp, n_fp, n_gt - n_tp), "ap_50": ap})
    # tracks of the truth: every visible object, matched class-agnostically by the scored detections
    rows = np.flatnonzero(scored)
    views = match_all(
        dets.frame[rows].astype(np.int64),
        dets.score[rows],
        dets.box[rows],
        truth.frame,
        truth.box,
        np.zeros(len(truth.frame), bool),
        config["iou_min"],
    )
    on = views >= 0
    report["truth_flips"] = label_flips(
        truth.instance[views[on]], dets.frame[rows[on]], dets.label_index[rows[on]]
    )
    on_out_of_set = np.zeros(len(dets), bool)  # what a false positive lies on, for the counts
    on_out_of_set[rows[on]] = ~inset[views[on]]
    n_tp, n_fp = int((tp & scored).sum()), int((fp & scored).sum())
    n_gt = int(regular.sum())
    report.update(prf(n_tp, n_fp, n_gt - n_tp))
    report["ap_50"] = float(np.mean(aps)) if aps else None
    report["mean_entropy"] = mean_entropy(dets.probs[tp & scored])
    report["per_class"] = per_class
    outcome = {"tp": tp & scored, "ignored": ignored & scored, "fp": fp & scored}
    report["matches"] = match_rows(dets, truth, labels, hit, outcome, regular)
    report["counts"] = {
        "tp": n_tp,
        "fp": n_fp,
        "fp_out_of_set": int((fp & scored & on_out_of_set).sum()),
        "fn": n_gt - n_tp,
        "ignored_detections": int((ignored & scored).sum()),
        "gt": n_gt,
        "gt_ignored": int((inset & truth.ignore).sum()),
        "gt_out_of_set": int((~inset).sum()),
        "classes": len(aps),
    }
    return report


def source_labels(pred: Prediction, rows: np.ndarray) -> np.ndarray:
    """The input scan's argmax label index of each refined row (joined on frame and `source_det`)."""
    src = pred.source
    key = src.frame.astype(np.int64) << 32 | src.det.astype(np.int64)
    order = np.argsort(key)
    want = pred.dets.frame[rows].astype(np.int64) << 32 | pred.dets.source_det[rows].astype(np.int64)
    at = np.minimum(np.searchsorted(key[order], want), max(len(key) - 1, 0))
    found = key[order][at] == want if len(key) else np.zeros(len(want), bool)
    if not found.all():
        bad = int(np.flatnonzero(~found)[0])
        raise BadInputError(
            pred.path,
            f"source_det {pred.dets.source_det[rows][bad]} of frame {pred.dets.frame[rows][bad]} is not in "
            "the input scan's detections.parquet",
        )
    return src.label_index[order][at]


def track_flips(pred: Prediction, score_min: float) -> dict[str, Any]:
    """Label flips along PRED's `track` column, and (refine output) of the input labels on the same rows."""
    dets = pred.dets
    out: dict[str, Any] = dict.fromkeys(("tracks", "source", "tracks_on_source_rows"))
    if dets.track is None:
        return out
    on = (dets.track != NO_TRACK) & (dets.score >= score_min)
    out["tracks"] = label_flips(dets.track[on], dets.frame[on], dets.label_index[on])
    if pred.source is not None and dets.source_det is not None:
        rows = np.flatnonzero(on & (dets.source_det != NO_TRACK))
        args = (dets.track[rows], dets.frame[rows])
        out["source"] = label_flips(*args, source_labels(pred, rows))
        out["tracks_on_source_rows"] = label_flips(*args, dets.label_index[rows])
    return out


def _rate(flips: dict | None) -> float | None:
    return None if flips is None else flips["rate"]


def evaluate(pred: Path, gt_scan: Path, config: dict | None = None) -> Report:
    """The whole report of PRED's thing detections against GT (keys: docs/eval-detections.md), to go
    into SCAN/eval/detections/ for a scan, OUT/eval/detections/ for a refine output.

    `config` sets keys of CONFIG (the others keep their defaults). Raises BadInputError naming the file
    when PRED is not a scan with detections or a refine output, when the two disagree (image size,
    labels, frames), or when GT has no detection truth and PRED no tracks (nothing could be scored).
    """
    cfg = resolve_config(CONFIG, values=config)
    truth_scan = Scan.open(gt_scan)
    prediction = load_prediction(pred, truth_scan)
    _check_frames(prediction, truth_scan)
    truth = load_truth(truth_scan, cfg)
    if truth is None and prediction.dets.track is None:
        raise BadInputError(
            truth_scan.root / OBJECT_VISIBILITY,
            "missing: with no truth and no `track` column in PRED there is nothing to score",
        )
    dets = prediction.dets
    base = score(dets, truth, truth_scan.meta.labels, cfg)
    tracks = track_flips(prediction, cfg["score_min"])
    truth_flips = base.pop("truth_flips")
    matches = base.pop("matches")
    scored = dets.score >= cfg["score_min"]
    report = {
        **{k: base[k] for k in ("precision", "recall", "f1", "ap_50", "mean_entropy")},
        "mean_entropy_all": mean_entropy(dets.probs[scored]),
        "label_flip_rate": _rate(truth_flips) if truth is not None else _rate(tracks["tracks"]),
        "label_flip_rate_tracks": _rate(tracks["tracks"]),
        "label_flip_rate_source": _rate(tracks["source"]),
        "time_per_frame_s": prediction.time_per_frame_s,
        "flip_tracks": "truth" if truth is not None else "pred",
        "flips": {"truth": truth_flips, **tracks},
        "per_class": base["per_class"],
        "counts": {
            "frames": len(truth_scan),
            "detections": len(dets),
            "scored": int(scored.sum()),
            "scored_other": int((scored & (dets.label_index >= len(truth_scan.meta.labels))).sum()),
            **base["counts"],
        },
        "pred": {
            "path": str(prediction.path),
            "kind": prediction.kind,
            "source": None if prediction.source_scan is None else str(prediction.source_scan),
        },
        "gt": str(truth_scan.root),
        "config": cfg,
    }
    folder = prediction.path.parent
    read = [prediction.path, truth_scan.root / OBJECT_VISIBILITY, truth_scan.root / OBJECTS]
    return Report(
        task=TASK,
        metrics=report,
        headline=HEADLINE_KEYS,
        out=default_out(folder if prediction.kind == "scan" else folder.parent, TASK),
        tables=("per_class",),
        match_table=matches,
        notes=f"Detections `{prediction.path}` against the truth of `{truth_scan.root}`.",
        read=tuple(p for p in read if p.is_file()),
    )
