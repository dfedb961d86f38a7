"""Matching propagated tracks with the current frame's detections: IoU, optimal assignment, an IoU gate.

Class-agnostic by default. The class is what the filter estimates and the detector confuses classes
(a cup seen as a bowl for a few frames), so gating on the class would refuse exactly the matches that
let the filter overturn a confusion. The optional class term adds `class_weight` × (1 − Bhattacharyya
coefficient of the track's belief and the detection's distribution) to the cost: between overlapping
objects of different classes it prefers the compatible pairing, but it never rejects a pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from pipelines.core.boxes2d import box_iou
from pipelines.core.categorical import bhattacharyya_coefficient

_INFEASIBLE = 1e6  # cost of a pair below the gate: chosen only when nothing else is left, then dropped


@dataclass
class Matches:
    """pairs (P, 2) [track, detection] indices; the unmatched tracks and detections, ascending."""

    pairs: np.ndarray
    unmatched_tracks: np.ndarray
    unmatched_detections: np.ndarray


def associate(
    track_boxes: np.ndarray,
    det_boxes: np.ndarray,
    iou_min: float,
    track_probs: np.ndarray | None = None,
    det_probs: np.ndarray | None = None,
    class_weight: float = 0.0,
) -> Matches:
    """One-to-one matches maximizing the number of pairs with IoU ≥ iou_min, then minimizing
    Σ (1 − IoU) (+ the class term when class_weight > 0 and both distributions are given)."""
    n, m = len(track_boxes), len(det_boxes)
    iou = box_iou(track_boxes, det_boxes)
    cost = 1.0 - iou
    if class_weight > 0 and track_probs is not None and det_probs is not None and n and m:
        cost = cost + class_weight * (1.0 - bhattacharyya_coefficient(track_probs, det_probs))
    feasible = iou >= iou_min
    rows, cols = linear_sum_assignment(np.where(feasible, cost, _INFEASIBLE))
    keep = feasible[rows, cols]
    pairs = np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64).reshape(-1, 2)
    return Matches(
        pairs=pairs,
        unmatched_tracks=np.setdiff1d(np.arange(n), pairs[:, 0]),
        unmatched_detections=np.setdiff1d(np.arange(m), pairs[:, 1]),
    )


def suppress(boxes: np.ndarray, scores: list[float], iou_max: float) -> np.ndarray:
    """Indices of the boxes kept by non-maximum suppression (`cv2.dnn.NMSBoxes`): a box overlapping a
    higher-scored kept one by `iou_max` or more is dropped. Kept indices by descending score."""
    xywh = [[float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])] for b in boxes]
    return np.asarray(cv2.dnn.NMSBoxes(xywh, list(map(float, scores)), 0.0, iou_max), int).reshape(-1)
