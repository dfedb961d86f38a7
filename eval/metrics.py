"""The metric code every evaluation shares: COCO's greedy matching, average precision and
precision/recall/F1, with one empty-input rule.

The rule: a metric with nothing to measure (no prediction for precision, no truth for recall or AP, no
match for a mean IoU) is None — null in report.json, "—" in report.md — never a made-up 1.0 or 0.0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from pipelines.core.categorical import entropy

RECALL_POINTS = np.linspace(0.0, 1.0, 101)  # COCO's recall thresholds


def greedy_match(iou: np.ndarray, ignore: np.ndarray, iou_min: float) -> np.ndarray:
    """COCO's matching; rows of `iou` are predictions by descending score, columns truths.

    Each prediction in turn takes the still unmatched truth of highest IoU ≥ iou_min, a regular one
    before an ignore region (`ignore`, per truth column). Returns the truth column per row, −1 when none.
    """
    match = np.full(iou.shape[0], -1)
    free = np.ones(iou.shape[1], bool)
    for d in range(iou.shape[0]):
        ok = free & (iou[d] >= iou_min)
        regular = ok & ~ignore
        pick = regular if regular.any() else ok
        if pick.any():
            g = int(np.argmax(np.where(pick, iou[d], -1.0)))
            match[d], free[g] = g, False
    return match


def match_by_score(iou: np.ndarray, score: np.ndarray, ignore: np.ndarray, iou_min: float) -> np.ndarray:
    """greedy_match of predictions in any order: they are taken by descending score (stable). Returns the
    truth column per prediction (in the given order), −1 when none."""
    order = np.argsort(-np.asarray(score), kind="stable")
    match = np.full(len(order), -1)
    match[order] = greedy_match(np.asarray(iou)[order], np.asarray(ignore), iou_min)
    return match


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int) -> float | None:
    """COCO AP of one class: 101-point interpolated precision over recall (None when n_gt is 0).

    `scores` and `tp` are the class's scored predictions (ignored ones left out) and whether each is a
    true positive; precision is made monotone (the running maximum from high recall down).
    """
    if n_gt == 0:
        return None
    order = np.argsort(-np.asarray(scores), kind="mergesort")
    hit = np.asarray(tp, bool)[order]
    tps, fps = np.cumsum(hit), np.cumsum(~hit)
    recall = tps / n_gt
    precision = np.maximum.accumulate((tps / np.maximum(tps + fps, 1))[::-1])[::-1]
    at = np.searchsorted(recall, RECALL_POINTS, side="left")
    q = np.zeros(len(RECALL_POINTS))
    q[at < len(precision)] = precision[at[at < len(precision)]]
    return float(q.mean())


def scored_ap(
    classes: Sequence[str],
    label: np.ndarray,
    score: np.ndarray,
    tp: np.ndarray,
    fp: np.ndarray,
    truth: Mapping[str, int],
) -> dict[str, float | None]:
    """average_precision per class: its true and false positives by score against its truth count."""
    out = {}
    for c in classes:
        rows = (label == c) & (tp | fp)
        out[c] = average_precision(score[rows], tp[rows], truth.get(c, 0))
    return out


def prf(tp: int, fp: int, fn: int) -> dict[str, float | None]:
    """Precision, recall, F1; None where the denominator is 0 (nothing predicted, nothing to find), and
    F1 None when either is; F1 is 0.0 when both are 0."""
    p = tp / (tp + fp) if tp + fp else None
    r = tp / (tp + fn) if tp + fn else None
    f1 = None if p is None or r is None else (2 * p * r / (p + r) if p + r > 0 else 0.0)
    return {"precision": p, "recall": r, "f1": f1}


def mean_of(values: Sequence[float | None]) -> float | None:
    """Mean of the values that are not None; None when there is none."""
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def mean_entropy(probs: np.ndarray) -> float | None:
    """Mean entropy (nats) of the rows' class distributions, None for no rows."""
    return float(entropy(probs).mean()) if len(probs) else None
