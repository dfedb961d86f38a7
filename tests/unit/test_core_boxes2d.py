"""Image-box IoU against closed forms and against shapely's polygon areas, with empty and NaN boxes."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box as shapely_box

from pipelines.core.boxes2d import box_iou, paired_box_iou


def test_box_iou_closed_forms() -> None:
    a = np.array([[0.0, 0.0, 10.0, 10.0]])
    b = np.array([[0.0, 0.0, 10.0, 10.0], [5.0, 0.0, 15.0, 10.0], [20.0, 0.0, 30.0, 10.0], [np.nan] * 4])
    np.testing.assert_allclose(box_iou(a, b), [[1.0, 50 / 150, 0.0, 0.0]])
    pair = np.array([[0, 0, 2, 2], [0, 0, 2, 2]])
    iou = box_iou(pair, np.array([[1, 1, 3, 3], [0, 0, 2, 2], [5, 5, 6, 6]]))
    assert iou == pytest.approx(np.array([[1 / 7, 1.0, 0.0], [1 / 7, 1.0, 0.0]]))


def test_box_iou_of_empty_inverted_and_missing_boxes() -> None:
    assert box_iou(np.zeros((0, 4)), np.zeros((3, 4))).shape == (0, 3)
    assert box_iou(np.zeros((2, 4)), np.zeros((0, 4))).shape == (2, 0)
    assert box_iou([3, 3, 3, 3], [3, 3, 3, 3])[0, 0] == 0.0  # two empty boxes: no union
    assert box_iou([2, 2, 0, 0], [0, 0, 2, 2])[0, 0] == 0.0  # an inverted box has no area
    with np.errstate(invalid="raise"):
        assert box_iou([np.nan, 0, 1, 1], [0, 0, 1, 1])[0, 0] == 0.0


def test_box_iou_matches_polygon_areas() -> None:
    rng = np.random.default_rng(7)
    lo = rng.uniform(0, 50, (40, 2))
    boxes = np.hstack([lo, lo + rng.uniform(0.5, 30, (40, 2))])
    a, b = boxes[:25], boxes[25:]
    ref = np.array(
        [
            [(pa := shapely_box(*p)).intersection(qb := shapely_box(*q)).area / pa.union(qb).area for q in b]
            for p in a
        ]
    )
    assert (ref > 0).any() and (ref == 0).any()
    np.testing.assert_allclose(box_iou(a, b), ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(box_iou(b, a), ref.T, rtol=1e-12, atol=1e-15)  # symmetric


def test_paired_box_iou_is_the_diagonal_of_box_iou() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 50, (20, 2))
    a = np.hstack([xy, xy + rng.uniform(-5, 20, (20, 2))])  # some inverted boxes among them
    b = np.hstack([xy + 3, xy + rng.uniform(1, 20, (20, 2))])
    np.testing.assert_array_equal(paired_box_iou(a, b), np.diagonal(box_iou(a, b)))
