"""Axis-aligned image boxes [x0, y0, x1, y1] (pixel edges): intersection over union.

One definition for the detection refinement (associating tracks with detections, suppressing
duplicates) and for `semmap eval detections` (matching detections with the truth), so both mean the
same overlap.
"""

from __future__ import annotations

import numpy as np


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of boxes `a` and `b` (broadcastable arrays of shape (..., 4)), by the rules of `box_iou`."""
    w = np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0])
    h = np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1])
    inter = np.clip(w, 0, None) * np.clip(h, 0, None)
    area_a = np.clip(a[..., 2] - a[..., 0], 0, None) * np.clip(a[..., 3] - a[..., 1], 0, None)
    area_b = np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)
    union = area_a + area_b - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) IoU of every box of `a` (N, 4) with every box of `b` (M, 4).

    An inverted box (x1 < x0 or y1 < y0) has zero area; a pair whose union is empty (two empty boxes)
    or not a number (a NaN coordinate) has IoU 0, never NaN, so a broken box matches nothing.
    """
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    return _iou(a[:, None, :], b[None, :, :])


def paired_box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) IoU of each box of `a` (N, 4) with the box of `b` (N, 4) in the same row (a matching's pairs,
    without the N×N matrix of `box_iou`)."""
    return _iou(np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4))
