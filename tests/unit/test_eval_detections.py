"""Detection metrics against hand-computed cases: box IoU, COCO matching with ignore regions, AP, flips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eval.detections import (
    CONFIG,
    Prediction,
    Truth,
    label_flips,
    score,
    track_flips,
)
from eval.metrics import average_precision, greedy_match, prf
from pipelines.errors import BadInputError
from pipelines.io.detections import NO_TRACK, Detections

LABELS = ["chair", "table", "tv"]  # K = 3, entry 3 is `other`
CFG = {k: p.default for k, p in CONFIG.items()} | {"score_min": 0.5}
A, B, C = [0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10]  # three disjoint 10×10 boxes


def _dets(rows: list[tuple], *, track: list[int] | None = None, source_det: list[int] | None = None):
    """Thing detections from (frame, label_index, score, box) rows; probs one-hot-ish on the label."""
    n, k1 = len(rows), len(LABELS) + 1
    probs = np.full((n, k1), 0.02, np.float32)
    for i, (_, lab, _, _) in enumerate(rows):
        probs[i, lab] = 1.0 - 0.02 * (k1 - 1)
    label = np.array([([*LABELS, "other"])[r[1]] for r in rows], dtype=object)
    return Detections(
        frame=np.array([r[0] for r in rows], np.int32),
        det=np.arange(n, dtype=np.int32),
        label=label,
        label_index=np.array([r[1] for r in rows], np.int32),
        score=np.array([r[2] for r in rows], np.float32),
        probs=probs,
        box=np.array([r[3] for r in rows], np.float32).reshape(n, 4),
        mask=np.full(n, "", dtype=object),
        kind=np.full(n, "thing", dtype=object),
        track=None if track is None else np.array(track, np.int32),
        source_det=None if source_det is None else np.array(source_det, np.int32),
    )


def _truth(rows: list[tuple]) -> Truth:
    """Object views from (frame, instance, label_index or −1, box, ignore) rows."""
    return Truth(
        frame=np.array([r[0] for r in rows], np.int64),
        instance=np.array([r[1] for r in rows], np.int64),
        label_index=np.array([r[2] for r in rows], np.int64),
        box=np.array([r[3] for r in rows], float).reshape(-1, 4),
        ignore=np.array([r[4] for r in rows], bool),
    )


def _shift(box: list[int], dx: float) -> list[float]:
    return [box[0] + dx, box[1], box[2] + dx, box[3]]


def test_greedy_matching_takes_the_best_free_truth_and_prefers_regular_over_ignore() -> None:
    ignore = np.array([False, False])
    # detection 0 (highest score) takes its best truth 1; detection 1 then gets truth 0
    assert greedy_match(np.array([[0.6, 0.9], [0.7, 0.8]]), ignore, 0.5).tolist() == [1, 0]
    # below the IoU threshold nothing matches; a taken truth is not matched twice
    assert greedy_match(np.array([[0.49, 0.0], [0.0, 0.3]]), ignore, 0.5).tolist() == [-1, -1]
    assert greedy_match(np.array([[0.9, 0.0], [0.8, 0.0]]), ignore, 0.5).tolist() == [0, -1]
    # a regular truth at IoU 0.55 wins over an ignore region at 0.95; the next detection takes the region
    iou = np.array([[0.55, 0.95], [0.1, 0.7]])
    assert greedy_match(iou, np.array([False, True]), 0.5).tolist() == [0, 1]


def test_average_precision_is_cocos_101_point_interpolation() -> None:
    # TP, FP, TP of 2 truths: precision 1, 1/2, 2/3 at recall 1/2, 1/2, 1; interpolated 1 up to recall
    # 0.5 (51 points) and 2/3 above (50 points)
    ap = average_precision(np.array([0.9, 0.8, 0.7]), np.array([True, False, True]), 2)
    assert ap == pytest.approx((51 + 50 * 2 / 3) / 101)
    # the order is by score, not by row
    assert average_precision(np.array([0.7, 0.9, 0.8]), np.array([True, True, False]), 2) == pytest.approx(ap)
    # one TP of three truths: recall reaches 1/3, so points 0.00 … 0.33 (34 of them) have precision 1
    assert average_precision(np.array([0.9]), np.array([True]), 3) == pytest.approx(34 / 101)
    assert average_precision(np.array([0.9, 0.8]), np.array([False, False]), 1) == 0.0
    assert average_precision(np.zeros(0), np.zeros(0, bool), 0) is None


def test_prf_is_none_where_it_cannot_be_computed() -> None:
    assert prf(3, 1, 2) == pytest.approx({"precision": 0.75, "recall": 0.6, "f1": 2 * 0.75 * 0.6 / 1.35})
    assert prf(0, 0, 4) == {"precision": None, "recall": 0.0, "f1": None}
    assert prf(0, 2, 0) == {"precision": 0.0, "recall": None, "f1": None}
    assert prf(0, 2, 3)["f1"] == 0.0


def test_label_flips_count_changes_between_consecutive_frames_of_each_track() -> None:
    # track 1 over frames 0, 1, 2, 3 (given out of order): a a a b → 1 flip in 3 pairs;
    # track 2 seen once: no pair; track 3: b a b → 2 flips in 2 pairs
    track = [1, 1, 1, 1, 2, 3, 3, 3]
    frame = [0, 1, 3, 2, 5, 0, 4, 9]
    label = [0, 0, 1, 0, 2, 1, 0, 1]
    assert label_flips(track, frame, label) == {"tracks": 3, "pairs": 5, "flips": 3, "rate": 0.6}
    assert label_flips([], [], [])["rate"] is None


def test_ignore_regions_are_neither_false_negatives_nor_false_positives() -> None:
    truth = _truth(
        [
            (0, 1, 0, A, False),  # a chair
            (0, 2, 0, B, True),  # a tiny chair: ignore region
            (0, 3, 0, C, True),  # another, never detected: no false negative
        ]
    )
    dets = _dets([(0, 0, 0.9, A), (0, 0, 0.8, _shift(B, 1)), (0, 0, 0.7, [60, 0, 70, 10])])
    r = score(dets, truth, LABELS, CFG)
    assert (r["counts"]["tp"], r["counts"]["fp"], r["counts"]["fn"]) == (1, 1, 0)
    assert r["counts"]["ignored_detections"] == 1 and r["counts"]["gt_ignored"] == 2
    assert (r["precision"], r["recall"]) == (0.5, 1.0)
    # AP: the ignored detection is left out: TP (0.9), FP (0.7) with one truth → AP 1
    assert r["ap_50"] == pytest.approx(1.0)
    assert r["per_class"]["chair"] == {
        "gt": 1,
        "tp": 1,
        "fp": 1,
        "fn": 0,
        "precision": 0.5,
        "recall": 1.0,
        "f1": pytest.approx(2 / 3),
        "ap_50": pytest.approx(1.0),
    }


def test_matching_is_class_aware_and_other_is_not_scored() -> None:
    truth = _truth(
        [
            (0, 1, 0, A, False),  # chair
            (0, 2, 1, B, False),  # table
            (0, 3, -1, C, False),  # a desk: out of the label set, no truth
            (1, 1, 0, A, False),  # the chair again in frame 1
        ]
    )
    dets = _dets(
        [
            (0, 2, 0.9, A),  # tv on the chair: FP, the chair is missed
            (0, 1, 0.8, B),  # table: TP
            (0, 1, 0.7, C),  # table on the desk: FP
            (1, 3, 0.9, A),  # `other` on the chair: not scored, the chair is missed
            (1, 0, 0.4, A),  # chair below score_min: dropped for P/R, counts for AP
        ]
    )
    r = score(dets, truth, LABELS, CFG)
    assert (r["counts"]["tp"], r["counts"]["fp"], r["counts"]["fn"], r["counts"]["gt"]) == (1, 2, 2, 3)
    assert r["counts"]["gt_out_of_set"] == 1
    assert r["counts"]["fp_out_of_set"] == 1  # the table on the desk; the tv on the chair is a confusion
    assert r["precision"] == pytest.approx(1 / 3) and r["recall"] == pytest.approx(1 / 3)
    # AP per class present in the truth: chair (2 truths, one TP at 0.4: recall 1/2 at precision 1),
    # table (2 detections: TP 0.8, FP 0.7 → AP 1); tv has no truth and is not averaged
    assert r["per_class"]["chair"]["ap_50"] == pytest.approx(51 / 101)
    assert r["per_class"]["table"]["ap_50"] == pytest.approx(1.0)
    assert r["per_class"]["tv"]["ap_50"] is None and r["per_class"]["tv"]["fp"] == 1
    assert r["ap_50"] == pytest.approx((51 / 101 + 1.0) / 2)
    # mean entropy over the one true positive, computed here from its probabilities
    p = dets.probs[1].astype(float)
    assert r["mean_entropy"] == pytest.approx(-(p * np.log(p)).sum(), rel=1e-6)
    # tracks of the truth, class-agnostic: the chair is seen as tv (frame 0) then `other` (frame 1):
    # 1 flip in 1 pair; the table once; the desk as table once
    assert r["truth_flips"] == {"tracks": 3, "pairs": 1, "flips": 1, "rate": 1.0}


def test_without_truth_every_truth_metric_is_none() -> None:
    r = score(_dets([(0, 0, 0.9, A)]), None, LABELS, CFG)
    assert all(r[k] is None for k in ("precision", "recall", "f1", "ap_50", "mean_entropy", "truth_flips"))
    assert r["per_class"] == {}


def test_flips_along_pred_tracks_and_of_the_source_labels() -> None:
    # the input scan: frame f, det d with its raw label; the refined rows point back by source_det
    source = _dets([(0, 0, 0.9, A), (1, 1, 0.9, A), (2, 0, 0.9, A), (3, 2, 0.9, A), (0, 1, 0.9, B)])
    source.det = np.array([0, 0, 0, 0, 1], np.int32)
    refined = _dets(
        [(0, 0, 0.9, A), (1, 0, 0.9, A), (2, 0, 0.9, A), (3, 0, 0.9, A), (4, 0, 0.6, A), (0, 1, 0.9, B)],
        track=[7, 7, 7, 7, 7, 8],
        source_det=[0, 0, 0, 0, NO_TRACK, 1],  # frame 4 is re-proposed: no source label
    )
    pred = Prediction("refine", Path("out/detections/detections.parquet"), refined, 0.01, source)
    out = track_flips(pred, 0.5)
    assert out["tracks"] == {"tracks": 2, "pairs": 4, "flips": 0, "rate": 0.0}
    # source labels along track 7 (frames 0–3): chair table chair tv → 3 flips in 3 pairs
    assert out["source"] == {"tracks": 2, "pairs": 3, "flips": 3, "rate": 1.0}
    assert out["tracks_on_source_rows"]["pairs"] == 3
    assert track_flips(pred, 0.95)["tracks"]["pairs"] == 0  # score_min applies to the rows
    refined.source_det[0] = 5
    with pytest.raises(BadInputError, match="source_det 5 of frame 0"):
        track_flips(pred, 0.5)
    plain = Prediction("scan", Path("scan/detections.parquet"), _dets([(0, 0, 0.9, A)]), None)
    assert track_flips(plain, 0.5) == {"tracks": None, "source": None, "tracks_on_source_rows": None}


def test_empty_detections_or_truth() -> None:
    truth = _truth([(0, 1, 0, A, False)])
    none = score(_dets([]), truth, LABELS, CFG)
    assert (none["precision"], none["recall"], none["ap_50"]) == (None, 0.0, 0.0)
    assert none["counts"]["fn"] == 1 and none["truth_flips"]["pairs"] == 0
    nothing = score(_dets([(0, 0, 0.9, A)]), _truth([]), LABELS, CFG)
    assert (nothing["precision"], nothing["recall"], nothing["ap_50"]) == (0.0, None, None)
    assert nothing["per_class"]["chair"]["fp"] == 1


def test_the_matches_table_lists_every_pair_and_the_unmatched_as_the_counts_say() -> None:
    D = [60, 0, 70, 10]
    truth = _truth(
        [
            (0, 1, 0, A, False),  # a chair, found
            (0, 2, 1, B, False),  # a table, found by the table detection (the chair one is wrong)
            (0, 3, 2, C, False),  # a tv, only detected below score_min: missed
            (0, 4, 0, D, True),  # a tiny chair: ignore region
            (1, 2, 1, A, False),  # the table in frame 1, not detected: missed
        ]
    )
    dets = _dets(
        [
            (0, 0, 0.9, A),  # tp, IoU 1
            (0, 0, 0.8, B),  # chair on the table: fp
            (0, 1, 0.7, _shift(B, 2)),  # tp, IoU 8/12
            (0, 0, 0.6, _shift(D, 1)),  # on the ignore region, IoU 9/11
            (0, 2, 0.2, C),  # below score_min: not judged
            (0, 3, 0.9, C),  # `other`: not scored
        ]
    )
    r = score(dets, truth, LABELS, CFG)
    rows = sorted(r["matches"].to_pylist(), key=lambda m: (m["outcome"], m["frame"], m["pred"] or 0))
    assert [(m["outcome"], m["element"], m["frame"], m["pred"], m["truth"]) for m in rows] == [
        ("fn", "tv", 0, None, 3),
        ("fn", "table", 1, None, 2),
        ("fp", "chair", 0, 1, None),
        ("ignored", "chair", 0, 3, 4),
        ("tp", "chair", 0, 0, 1),
        ("tp", "table", 0, 2, 2),
    ]
    assert [m["iou"] for m in rows] == pytest.approx([None, None, None, 9 / 11, 1.0, 8 / 12])
    assert [m["score"] for m in rows] == pytest.approx([None, None, 0.8, 0.6, 0.9, 0.7])
    outcomes = [m["outcome"] for m in rows]
    c = r["counts"]
    assert (c["tp"], c["fp"], c["fn"], c["ignored_detections"]) == (2, 1, 2, 1)
    assert [outcomes.count(k) for k in ("tp", "fp", "fn", "ignored")] == [c["tp"], c["fp"], c["fn"], 1]
    assert score(dets, None, LABELS, CFG)["matches"] is None
