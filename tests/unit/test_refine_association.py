"""Association of propagated tracks with detections on constructed cases."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.detections.association import associate


def _pairs(m) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in m.pairs}


def test_assignment_beats_greedy() -> None:
    """Greedy takes A–X (IoU 1) and leaves B with Y (0.375, below the gate): one pair. The optimal
    assignment pairs A–Y (7/13) and B–X (9/11): two pairs."""
    tracks = np.array([[0.0, 0, 10, 10], [1.0, 0, 11, 10]])  # A, B
    dets = np.array([[0.0, 0, 10, 10], [-3.0, 0, 7, 10]])  # X, Y
    m = associate(tracks, dets, iou_min=0.5)
    assert _pairs(m) == {(0, 1), (1, 0)}
    assert len(m.unmatched_tracks) == 0 and len(m.unmatched_detections) == 0


def test_gate_rejects_weak_overlaps() -> None:
    tracks = np.array([[0.0, 0, 10, 10]])
    dets = np.array([[6.0, 0, 16, 10]])  # IoU 4/16 = 0.25
    assert len(associate(tracks, dets, iou_min=0.3).pairs) == 0
    assert _pairs(associate(tracks, dets, iou_min=0.2)) == {(0, 0)}


def test_unmatched_sides_and_empty_inputs() -> None:
    tracks = np.array([[0.0, 0, 10, 10], [100.0, 100, 120, 120], [np.nan] * 4])
    dets = np.array([[1.0, 1, 11, 11], [300.0, 300, 310, 310]])
    m = associate(tracks, dets, iou_min=0.3)
    assert _pairs(m) == {(0, 0)}
    np.testing.assert_array_equal(m.unmatched_tracks, [1, 2])
    np.testing.assert_array_equal(m.unmatched_detections, [1])
    for t, d in ((tracks, np.zeros((0, 4))), (np.zeros((0, 4)), dets)):
        m = associate(t, d, iou_min=0.3)
        assert len(m.pairs) == 0
        assert len(m.unmatched_tracks) == len(t) and len(m.unmatched_detections) == len(d)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_class_term_pairs_overlapping_objects_by_class(order: tuple[int, int]) -> None:
    """A chair track and a table track, both propagated onto the same place (a chair at a table);
    the chair detection overlaps the table track slightly more. Class-agnostic, IoU decides; with the
    class term the compatible pairing wins."""
    chair, table = np.array([0.9, 0.05, 0.05]), np.array([0.05, 0.9, 0.05])
    tracks = np.array([[0.0, 0, 100, 100], [2.0, 0, 102, 100]])
    track_probs = np.stack([chair, table])
    dets = np.array([[2.0, 0, 102, 100], [0.0, 0, 100, 100]])[
        list(order)
    ]  # the chair sits on the table's box
    det_probs = np.stack([chair, table])[list(order)]
    agnostic = associate(tracks, dets, 0.3, track_probs, det_probs, class_weight=0.0)
    by_class = associate(tracks, dets, 0.3, track_probs, det_probs, class_weight=0.5)
    chair_det, table_det = order.index(0), order.index(1)
    assert _pairs(by_class) == {(0, chair_det), (1, table_det)}
    assert _pairs(agnostic) == {(0, table_det), (1, chair_det)}  # pure IoU swaps them
