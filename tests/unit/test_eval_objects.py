"""Object-map metrics against hand-computed cases: matching, box AP/F1, duplicates, class accuracy, the
point protocol (sample assignment, mask AP, ScanNet's ignore rule) and the long-term rules."""

from __future__ import annotations

import numpy as np
import pytest

from eval.metrics import match_by_score
from eval.objects import (
    NO_INSTANCE,
    POINT_IOUS,
    SAMPLE_TOL_M,
    MapObjects,
    TruthObjects,
    agnostic_level,
    box_level,
    evaluate,
    longterm,
    mask_overlaps,
    point_level,
    sample_instances_in_boxes,
)
from pipelines.core.boxes3d import iou_matrix
from pipelines.errors import ConfigError

LABELS = ["chair", "table", "tv"]


def _map(rows: list[tuple], active: list[bool] | None = None) -> MapObjects:
    """Map objects from (instance, label, score, centre, size, yaw) rows."""
    n = len(rows)
    return MapObjects(
        instance=np.array([r[0] for r in rows], np.int64),
        label=np.array([r[1] for r in rows], dtype=object),
        centre=np.array([r[3] for r in rows], float).reshape(n, 3),
        size=np.array([r[4] for r in rows], float).reshape(n, 3),
        yaw=np.array([r[5] if len(r) > 5 else 0.0 for r in rows], float),
        score=np.array([r[2] for r in rows], float),
        active=np.ones(n, bool) if active is None else np.array(active),
    )


def _truth(rows: list[tuple]) -> TruthObjects:
    """Truth objects from (instance, label, counted, centre, size) rows (in_set = counted unless label
    is outside LABELS)."""
    n = len(rows)
    return TruthObjects(
        instance=np.array([r[0] for r in rows], np.int64),
        label=np.array([r[1] for r in rows], dtype=object),
        centre=np.array([r[3] for r in rows], float).reshape(n, 3),
        size=np.array([r[4] for r in rows], float).reshape(n, 3),
        yaw=np.zeros(n),
        in_set=np.array([r[1] in LABELS for r in rows], bool),
        counted=np.array([r[2] for r in rows], bool),
    )


UNIT = (1.0, 1.0, 1.0)


def _iou(pred: MapObjects, gt: TruthObjects) -> np.ndarray:
    return iou_matrix(pred.tuples(), gt.tuples())


def test_match_by_score_takes_best_free_truth_and_counted_before_ignored() -> None:
    iou = np.array([[0.6, 0.9], [0.7, 0.0], [0.8, 0.8]])
    # row 2 (score 0.9) first: counted column 0 (0.8) before ignored column 1 (0.8)
    m = match_by_score(iou, np.array([0.5, 0.4, 0.9]), np.array([False, True]), 0.5)
    assert m.tolist() == [1, -1, 0]
    assert match_by_score(iou, np.array([0.5, 0.4, 0.9]), np.array([False, True]), 0.95).tolist() == [-1] * 3


def test_box_level_ap_f1_at_both_thresholds() -> None:
    gt = _truth([(1, "chair", True, (0, 0, 0.5), UNIT), (2, "table", True, (5, 0, 0.5), UNIT)])
    pred = _map(
        [
            (10, "chair", 0.9, (0, 0, 0.5), UNIT),  # exact: tp at both
            (11, "chair", 0.8, (0.1, 0, 0.5), UNIT),  # a second chair on the same truth: fp
            (12, "table", 0.7, (5.5, 0, 0.5), UNIT),  # shifted by half: IoU 1/3 → tp at 0.25 only
        ]
    )
    box, per_class, outcome = box_level(pred, gt, _iou(pred, gt), np.ones(3, bool))
    assert _iou(pred, gt)[2, 1] == pytest.approx(1 / 3)
    assert box["ap_25"] == pytest.approx(1.0)  # chair: tp then fp (AP 1); table: tp
    assert box["ap_50"] == pytest.approx(0.5)  # table: AP 0
    assert (box["tp_25"], box["fp_25"], box["fn_25"]) == (2, 1, 0)
    assert (box["tp_50"], box["fp_50"], box["fn_50"]) == (1, 2, 1)
    assert box["precision_25"] == pytest.approx(2 / 3) and box["recall_25"] == 1.0
    assert box["f1_50"] == pytest.approx(2 * (1 / 3) * 0.5 / (1 / 3 + 0.5))
    assert box["iou_mean_25"] == pytest.approx((1 + 1 / 3) / 2)
    assert per_class["table"]["box_ap_50"] == 0.0 and per_class["table"]["box_ap_25"] == 1.0
    assert outcome.tolist() == ["tp", "fp", "fp"]


def test_box_ap_orders_by_score() -> None:
    """A false positive above the true one halves the precision at full recall (AP 0.5, not 1)."""
    gt = _truth([(1, "chair", True, (0, 0, 0.5), UNIT)])
    pred = _map([(10, "chair", 0.9, (3, 0, 0.5), UNIT), (11, "chair", 0.5, (0, 0, 0.5), UNIT)])
    box, _, _ = box_level(pred, gt, _iou(pred, gt), np.ones(2, bool))
    assert box["ap_50"] == pytest.approx(0.5)


def test_wrong_class_is_fp_and_fn_but_ignore_regions_take_any_class() -> None:
    gt = _truth(
        [
            (1, "chair", True, (0, 0, 0.5), UNIT),
            (2, "desk", False, (5, 0, 0.5), UNIT),  # out of the label set: ignore region
            (3, "tv", False, (9, 0, 0.5), UNIT),  # in the set but barely seen: ignore region
        ]
    )
    pred = _map(
        [
            (10, "table", 0.9, (0, 0, 0.5), UNIT),  # wrong class on the chair
            (11, "table", 0.8, (5, 0, 0.5), UNIT),  # on the desk: ignored
            (12, "tv", 0.7, (9, 0, 0.5), UNIT),  # on the barely seen tv: ignored
            (13, "other", 0.6, (20, 0, 0.5), UNIT),  # names no class: not scored
        ]
    )
    named = pred.label != "other"
    box, per_class, outcome = box_level(pred, gt, _iou(pred, gt), named)
    assert (box["tp_50"], box["fp_50"], box["fn_50"], box["ignored_50"]) == (0, 1, 1, 2)
    assert box["ap_50"] == 0.0  # the only class with truth (chair) got nothing
    assert outcome.tolist() == ["fp", "ignored", "ignored", "unscored"]
    assert per_class["chair"]["gt"] == 1 and per_class["table"]["gt"] == 0
    _, _, _, agnostic = agnostic_level(pred, gt, _iou(pred, gt))
    assert agnostic["class_accuracy"] == 0.0  # the chair is matched, but named table


def test_duplicates_and_class_accuracy() -> None:
    gt = _truth([(i, "chair", True, (3 * i, 0, 0.5), UNIT) for i in range(1, 5)])
    rows = [(10 + i, "chair" if i < 3 else "table", 0.9, (3 * i, 0, 0.5), UNIT) for i in range(1, 5)]
    rows.append((20, "chair", 0.5, (3.2, 0, 0.5), UNIT))  # second box on object 1 (IoU 0.67): duplicate
    rows.append((21, "chair", 0.4, (30, 0, 0.5), UNIT))  # far from everything: fp, not a duplicate
    pred = _map(rows)
    m, dup, frag, stats = agnostic_level(pred, gt, _iou(pred, gt))
    assert dup.tolist() == [False] * 4 + [True, False] and not frag.any()
    assert m.tolist() == [0, 1, 2, 3, -1, -1]
    assert stats["class_accuracy"] == pytest.approx(0.5)  # objects 3 and 4 named table
    assert stats["per_class"] == {"chair": 0.5}


def test_duplicate_that_overlaps_a_free_truth_is_matched_there_not_duplicate() -> None:
    """Greedy matching first: a box overlapping a taken object and a free one takes the free one."""
    gt = _truth([(1, "chair", True, (0, 0, 0.5), UNIT), (2, "chair", True, (0.6, 0, 0.5), UNIT)])
    pred = _map([(10, "chair", 0.9, (0, 0, 0.5), UNIT), (11, "chair", 0.5, (0.3, 0, 0.5), UNIT)])
    m, dup, _, _ = agnostic_level(pred, gt, _iou(pred, gt))
    assert m.tolist() == [0, 1] and not dup.any()


def test_fragments_are_partial_views_inside_a_mapped_object() -> None:
    """A box mostly inside an object another box already maps is a fragment (its IoU, 1/16, is below the
    duplicate threshold); one mostly outside, or inside an object nobody maps, is a plain false positive."""
    gt = _truth([(1, "couch", False, (0, 0, 0.5), (2.0, 2.0, 1.0)), (2, "chair", True, (9, 0, 0.5), UNIT)])
    small = (0.5, 0.5, 1.0)
    pred = _map(
        [
            (10, "couch", 0.9, (0, 0, 0.5), (2.0, 2.0, 1.0)),  # the couch
            (11, "couch", 0.5, (0.5, 0.5, 0.5), small),  # a quarter of it, inside: fragment
            (12, "couch", 0.5, (1.1, 0, 0.5), small),  # 30 % inside: false positive
            (13, "chair", 0.5, (9.2, 0.2, 0.5), (0.6, 0.6, 1.0)),  # most of the chair: matched (IoU 0.36)
            (14, "chair", 0.4, (8.8, -0.2, 0.5), (0.4, 0.4, 1.0)),  # another piece (IoU 0.16): fragment
        ]
    )
    _, dup, frag, _ = agnostic_level(pred, gt, _iou(pred, gt))
    assert not dup.any()
    assert frag.tolist() == [False, True, False, False, True]


# --- point level ---------------------------------------------------------------------------------------


def test_samples_take_smallest_box_or_highest_score() -> None:
    big = (1, "table", 0.9, (0, 0, 0.5), (2.0, 2.0, 1.0))
    small = (2, "chair", 0.3, (0.5, 0, 0.5), (0.4, 0.4, 0.4))
    boxes = _map([big, small])
    pts = np.array([[0.5, 0, 0.5], [-0.5, 0, 0.5], [5, 5, 5], [0, 0, 1.0 + SAMPLE_TOL_M / 2]])
    assert sample_instances_in_boxes(pts, boxes, "smallest").tolist() == [2, 1, NO_INSTANCE, 1]
    assert sample_instances_in_boxes(pts, boxes, "score").tolist() == [1, 1, NO_INSTANCE, 1]
    # equal boxes: the higher score wins under both rules
    twin = _map([(1, "chair", 0.3, (0, 0, 0), UNIT), (2, "chair", 0.8, (0, 0, 0), UNIT)])
    for tie in ("smallest", "score"):
        assert sample_instances_in_boxes(np.zeros((1, 3)), twin, tie).tolist() == [2]


def test_samples_follow_the_box_yaw() -> None:
    boxes = _map([(7, "tv", 0.5, (0, 0, 0), (2.0, 0.2, 1.0), np.pi / 2)])  # long side along world y
    pts = np.array([[0, 0.9, 0], [0.9, 0, 0]])
    assert sample_instances_in_boxes(pts, boxes).tolist() == [7, NO_INSTANCE]


def test_mask_overlaps_counts_joint_samples() -> None:
    inter, p_size, g_size = mask_overlaps(np.array([0, 0, 1, -1, 1]), np.array([0, 1, 1, 1, -1]), 2, 2)
    assert inter.tolist() == [[1, 1], [0, 1]]
    assert p_size.tolist() == [2, 2] and g_size.tolist() == [1, 3]


def test_point_level_mask_ap_with_thresholds() -> None:
    """Truth chair 1: 10 samples; chair 2: 10; a barely seen tv 3 (ignored): 10; floor: 10 (instance 0).
    Prediction 100 covers 8 of chair 1 and 2 floor samples (IoU 8/12), 101 covers chair 2 exactly, 102
    lies on the tv (not a false positive), 103 on the floor only (a false positive)."""
    gt = _truth(
        [
            (1, "chair", True, (0, 0, 0), UNIT),
            (2, "chair", True, (5, 0, 0), UNIT),
            (3, "tv", False, (9, 0, 0), UNIT),
        ]
    )
    pred = _map(
        [
            (100, "chair", 0.9, (0, 0, 0), UNIT),
            (101, "chair", 0.8, (5, 0, 0), UNIT),
            (102, "tv", 0.7, (9, 0, 0), UNIT),
            (103, "chair", 0.95, (20, 0, 0), UNIT),
        ]
    )
    sample_gt = np.repeat([1, 2, 3, 0], 10)
    sample_pred = np.full(40, NO_INSTANCE)
    sample_pred[:8] = 100
    sample_pred[10:20] = 101
    sample_pred[20:30] = 102
    sample_pred[30:32] = 100
    sample_pred[32:40] = 103
    out, per_class = point_level(sample_pred, sample_gt, pred, gt, np.ones(4, bool))
    # chair ranking: 103 fp (0.95), 100 tp while IoU ≥ thr (0.9), 101 tp (0.8); 2 truths
    # both tp: precision after each is 0, 1/2, 2/3 → 101-point AP = 2/3 (the running max from the right)
    # only 101 tp: 0, 0, 1/3 at recall 0.5 → AP = 1/3 · (51/101)
    both, one = 2 / 3, 51 / 101 / 3
    assert out["ap_25"] == pytest.approx(both) and out["ap_50"] == pytest.approx(both)
    expected = [both if t <= 8 / 12 else one for t in POINT_IOUS]
    assert out["ap"] == pytest.approx(np.mean(expected))
    assert per_class["chair"]["point_ap"] == pytest.approx(np.mean(expected))
    assert "tv" not in per_class  # no counted truth
    assert out["samples"] == 40 and out["samples_assigned"] == 38 and out["object_samples"] == 30


def test_point_level_takes_any_per_sample_instances() -> None:
    """The protocol needs only per-sample instance ids (how a voxel map plugs in): a perfect labelling
    scores 1 at every threshold."""
    gt = _truth([(1, "chair", True, (0, 0, 0), UNIT), (2, "table", True, (5, 0, 0), UNIT)])
    pred = _map([(7, "chair", 0.5, (0, 0, 0), UNIT), (8, "table", 0.5, (99, 0, 0), UNIT)])
    sample_gt = np.array([1, 1, 1, 2, 2, 0])
    out, _ = point_level(np.array([7, 7, 7, 8, 8, -1]), sample_gt, pred, gt, np.ones(2, bool))
    assert out["ap"] == out["ap_50"] == out["ap_25"] == 1.0


# --- long term -----------------------------------------------------------------------------------------


def _session2() -> tuple[TruthObjects, list[dict]]:
    """Session-2 truth: chairs 1 (moved from x=10), 2 and 3 unchanged, 4 added; table 5 removed at x=20."""
    gt = _truth(
        [
            (1, "chair", True, (0, 0, 0.5), UNIT),
            (2, "chair", True, (3, 0, 0.5), UNIT),
            (3, "chair", True, (6, 0, 0.5), UNIT),
            (4, "chair", True, (9, 3, 0.5), UNIT),
        ]
    )
    changes = [
        {"instance": 1, "label": "chair", "change": "moved", "old_centre": [10, 0, 0.5]},
        {"instance": 5, "label": "table", "change": "removed", "old_centre": [20, 0, 0.5]},
        {"instance": 4, "label": "chair", "change": "added", "old_centre": None},
        {"instance": 6, "label": "desk", "change": "removed", "old_centre": [30, 0, 0.5]},  # out of set
    ]
    return gt, changes


def _longterm(rows: list[tuple], status: list[bool]) -> dict:
    gt, changes = _session2()
    every = _map(rows, status)
    active, removed = every.select(every.active), every.select(~every.active)
    m, _, _, _ = agnostic_level(active, gt, _iou(active, gt))
    return longterm(active, removed, gt, changes, m, LABELS, 0.1)


def test_longterm_all_handled() -> None:
    rows = [
        (1, "chair", 0.9, (0, 0, 0.5), UNIT),
        (2, "chair", 0.9, (3, 0, 0.5), UNIT),
        (3, "chair", 0.9, (6, 0, 0.5), UNIT),
        (5, "table", 0.9, (20, 0, 0.5), UNIT),  # removed by the map
        (6, "chair", 0.9, (30, 0, 0.5), UNIT),  # the desk (out of set) still mapped: not counted
    ]
    lt = _longterm(rows, [True, True, True, False, True])
    assert lt["changed"] == 2 and lt["changed_handled"] == 1.0
    assert lt["false_removals"] == 0.0 and lt["unchanged"] == 2
    assert lt["added"] == 1 and lt["added_mapped"] == 0.0


def test_longterm_stale_moved_and_removed_and_a_false_removal() -> None:
    rows = [
        (1, "chair", 0.9, (10.3, 0, 0.5), UNIT),  # the moved chair still at its old place (0.3 off)
        (7, "chair", 0.9, (0, 0, 0.5), UNIT),  # and mapped at its new one
        (2, "chair", 0.9, (3, 0, 0.5), UNIT),
        (3, "chair", 0.9, (6, 0, 0.5), UNIT),  # removed by the map although unchanged
        (5, "table", 0.9, (20, 0.56, 0.5), UNIT),  # the removed table kept, grown box just reaches
    ]
    lt = _longterm(rows, [True, True, True, False, True])
    assert lt["changed_handled"] == 0.0 and lt["moved_handled"] == 0.0 and lt["removed_handled"] == 0.0
    assert lt["stale"] == 2
    assert lt["false_removals"] == pytest.approx(0.5) and lt["falsely_removed"] == 1


def test_longterm_moved_but_not_mapped_at_new_place_is_not_handled() -> None:
    rows = [(2, "chair", 0.9, (3, 0, 0.5), UNIT), (3, "chair", 0.9, (6, 0, 0.5), UNIT)]
    lt = _longterm(rows, [True, True])
    assert lt["moved_handled"] == 0.0 and lt["removed_handled"] == 1.0 and lt["changed_handled"] == 0.5


def test_longterm_changes_the_session_never_saw_are_counted_apart() -> None:
    gt, changes = _session2()
    changes[0]["old_place_seen_px"] = 500  # the moved chair's old place: hardly looked at
    changes[1]["old_place_seen_px"] = 5000  # the removed table's: seen
    rows = [(1, "chair", 0.9, (10, 0, 0.5), UNIT), (5, "table", 0.9, (20, 0, 0.5), UNIT)]
    every = _map(rows, [True, False])
    active, removed = every.select(every.active), every.select(~every.active)
    m, _, _, _ = agnostic_level(active, gt, _iou(active, gt))
    lt = longterm(active, removed, gt, changes, m, LABELS, 0.1, min_seen_px=2000)
    assert lt["unobservable"] == 1 and lt["changed"] == 1 and lt["moved"] == 0
    assert lt["changed_handled"] == 1.0  # the table, forgotten; the stale chair is not held against it
    lt_all = longterm(active, removed, gt, changes, m, LABELS, 0.1)
    assert lt_all["unobservable"] == 0 and lt_all["changed_handled"] == 0.5


def test_config_rejects_unknown_keys_and_choices(tmp_path) -> None:
    """evaluate's `config` goes through resolve_config: unknown keys and values off their choices fail
    before anything is read."""
    with pytest.raises(ConfigError, match="unknown key 'iou'"):
        evaluate(tmp_path, tmp_path, {"iou": 0.3})
    with pytest.raises(ConfigError, match="point_tie must be one of"):
        evaluate(tmp_path, tmp_path, {"point_tie": "largest"})


def test_empty_map_and_empty_truth_give_nulls_not_numbers() -> None:
    gt, empty = _truth([(1, "chair", True, (0, 0, 0.5), UNIT)]), _map([])
    box, _, _ = box_level(empty, gt, _iou(empty, gt), np.zeros(0, bool))
    assert box["recall_50"] == 0.0 and box["precision_50"] is None and box["ap_50"] == 0.0
    assert agnostic_level(empty, gt, _iou(empty, gt))[3]["class_accuracy"] is None
    nothing, one = _truth([]), _map([(1, "chair", 0.5, (0, 0, 0), UNIT)])
    box, _, _ = box_level(one, nothing, _iou(one, nothing), np.ones(1, bool))
    assert box["precision_50"] == 0.0 and box["recall_50"] is None and box["ap_50"] is None
    out, per_class = point_level(np.array([1, -1]), np.array([0, 0]), one, nothing, np.ones(1, bool))
    assert out["ap"] is None and per_class == {}
