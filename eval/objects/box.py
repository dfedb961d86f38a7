"""Box level of the object-map evaluation: class-aware precision/recall/F1 and AP at the box IoUs,
and the class-agnostic duplicates, fragments and class accuracy."""

from __future__ import annotations

from typing import Any

import numpy as np

from eval.metrics import match_by_score, mean_of, prf, scored_ap
from eval.objects.model import AGNOSTIC_IOU, BOX_IOUS, FRAGMENT_INSIDE, MapObjects, TruthObjects, count_labels
from pipelines.core.boxes3d import box_volume, intersection_volume


def same_class(pred_label: np.ndarray, gt_label: np.ndarray, gt_counted: np.ndarray) -> np.ndarray:
    """(P, G) pairs a class-aware matching may join: the same class, or any class on an ignore region."""
    return (np.asarray(pred_label)[:, None] == np.asarray(gt_label)[None, :]) | ~np.asarray(gt_counted, bool)[
        None
    ]


def box_level(
    pred: MapObjects, truth: TruthObjects, iou: np.ndarray, named: np.ndarray
) -> tuple[dict, dict, np.ndarray]:
    """Class-aware precision/recall/F1 and AP at each of BOX_IOUS; per-class rows; and per prediction its
    outcome at IoU 0.5 (tp, fp, ignored; `other` rows, which name no class, are `unscored`)."""
    allowed = same_class(pred.label, truth.label, truth.counted) & named[:, None]
    n_gt = count_labels(truth.label[truth.counted])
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
