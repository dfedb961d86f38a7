"""`semmap refine-detections` end to end on a small synthetic home with the harsh simulated detector."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.detections import CONFIG, evaluate, load_prediction, load_truth, match_all
from pipelines.core.categorical import entropy
from pipelines.io.config import resolve_config
from pipelines.io.detections import NO_MASK, NO_TRACK, REFINE_COLUMNS, THING, read_detections
from pipelines.io.scan_format import DETECTIONS_SCHEMA
from pipelines.io.scan_reader import Scan
from semmap_cli.main import cli


def invoke(*args: object) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.output


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Preset tiny (160×120, two rooms), harsh detector, seed 0, 200 frames."""
    path = tmp_path_factory.mktemp("refine") / "tiny"
    code, out = invoke("synth", path, "--preset", "tiny", "--detector", "harsh", "--frames", 200, "-q")
    assert code == 0, out
    return path


@pytest.fixture(scope="module")
def refined(scan: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("refine-out")
    code, text = invoke("refine-detections", scan, out, "--json")
    assert code == 0, text
    return out, json.loads(text)


@pytest.fixture(scope="module")
def causal(scan: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("refine-causal")
    code, text = invoke("refine-detections", scan, out, "--preset", "causal", "--json")
    assert code == 0, text
    return out


def test_refinement_raises_recall_and_lowers_entropy(scan: Path, refined: tuple[Path, dict]) -> None:
    """Thresholds from the data: the gains must exceed two standard errors of the unrefined figures
    (binomial for recall; the spread of the input's entropies for the mean entropy)."""
    out, _ = refined
    raw, ref = evaluate(scan, scan).metrics, evaluate(out, scan).metrics
    n_gt = raw["counts"]["gt"]
    se_recall = np.sqrt(raw["recall"] * (1 - raw["recall"]) / n_gt)
    assert ref["recall"] - raw["recall"] > 2 * se_recall, (raw["recall"], ref["recall"], se_recall)
    inp = read_detections(scan / "detections.parquet")
    scored = (inp.kind == THING) & (inp.score >= 0.3)
    se_entropy = entropy(inp.probs[scored]).std() / np.sqrt(raw["counts"]["tp"])
    assert ref["mean_entropy"] < raw["mean_entropy"] - 2 * se_entropy, (
        raw["mean_entropy"],
        ref["mean_entropy"],
    )
    se_precision = np.sqrt(raw["precision"] * (1 - raw["precision"]) / raw["counts"]["scored"])
    assert ref["precision"] > raw["precision"] - 2 * se_precision  # recall is not bought with precision
    assert ref["time_per_frame_s"] is not None and ref["time_per_frame_s"] > 0


def test_output_has_the_input_schema_plus_tracks(scan: Path, refined: tuple[Path, dict]) -> None:
    out, summary = refined
    folder = out / "detections"
    schema = pq.read_schema(folder / "detections.parquet")
    assert schema.names == [*DETECTIONS_SCHEMA.names, *REFINE_COLUMNS]
    dets = read_detections(folder / "detections.parquet", n_labels=80)
    inp = read_detections(scan / "detections.parquet", n_labels=80)
    np.testing.assert_allclose(dets.probs.sum(axis=1), 1.0, atol=1e-5)
    things = dets.kind == THING
    np.testing.assert_array_equal(dets.label_index[things], dets.probs[things].argmax(axis=1))
    assert np.all(dets.track[things] >= 0) and np.all(dets.track[~things] == NO_TRACK)
    reproposed = things & (dets.source_det == NO_TRACK)
    assert reproposed.sum() == summary["counts"]["reproposed"] > 0
    assert (things & ~reproposed).sum() == (inp.kind == THING).sum()  # every detection is kept
    # within a frame: things by descending score, then stuff, det numbered from 0
    for _, rows in dets.by_frame().items():
        np.testing.assert_array_equal(dets.det[rows], np.arange(len(rows)))
        k = dets.kind[rows]
        assert list(k) == sorted(k, key=lambda x: x != THING)
        assert np.all(np.diff(dets.score[rows][k == THING]) <= 0)
    # stuff rows pass through unchanged
    key = {(f, d): i for i, (f, d) in enumerate(zip(inp.frame, inp.det, strict=True))}
    for i in np.flatnonzero(~things)[:50]:
        j = key[(dets.frame[i], dets.source_det[i])]
        assert dets.label[i] == inp.label[j] and np.array_equal(dets.box[i], inp.box[j])
    # masks: detections hard-linked to the input's, re-proposals written, boxes enclose them
    for i in np.flatnonzero(things)[:200]:
        assert dets.mask[i] != NO_MASK
        path = folder / dets.mask[i]
        if not reproposed[i]:
            j = key[(dets.frame[i], dets.source_det[i])]
            assert path.samefile(scan / inp.mask[j])
        else:
            m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            vv, uu = np.nonzero(m)
            b = dets.box[i]
            assert b[0] <= uu.min() and uu.max() + 1 <= b[2] and b[1] <= vv.min() and vv.max() + 1 <= b[3]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["timings_s"]["per_frame"] > 0
    assert manifest["counts"]["depth"] is True


def test_rerun_is_skipped_and_no_depth_preset_runs(scan: Path, refined: tuple[Path, dict]) -> None:
    out, _ = refined
    code, text = invoke("refine-detections", scan, out, "--json")
    assert code == 0 and json.loads(text)["skipped"] is True
    code, text = invoke("refine-detections", scan, out / "nodepth", "--preset", "no-depth", "--json")
    assert code == 0, text
    counts = json.loads(text)["counts"]
    assert (
        counts["depth"] is False and counts["plane_homographies"] == 0 and counts["rotation_homographies"] > 0
    )


def _views_found(pred: Path, gt: Path) -> np.ndarray:
    """For every counted truth view of `gt`, whether a scored detection of `pred` matches it (the class-aware
    matching of `semmap eval detections`)."""
    cfg = resolve_config(CONFIG)
    scan = Scan.open(gt)
    truth, k = load_truth(scan, cfg), len(scan.meta.labels)
    dets = load_prediction(pred, scan).dets
    rows = np.flatnonzero((dets.score >= cfg["score_min"]) & (dets.label_index >= 0) & (dets.label_index < k))
    gt_rows = np.flatnonzero(truth.label_index >= 0)
    hit = match_all(
        dets.frame[rows].astype(np.int64) * (k + 1) + dets.label_index[rows],
        dets.score[rows], dets.box[rows],
        truth.frame[gt_rows] * (k + 1) + truth.label_index[gt_rows], truth.box[gt_rows],
        truth.ignore[gt_rows], cfg["iou_min"],
    )  # fmt: skip
    found = np.zeros(len(truth.frame), bool)
    found[gt_rows[hit[hit >= 0]]] = True
    return found[(truth.label_index >= 0) & ~truth.ignore]


def test_forward_backward_beats_the_causal_filter_on_recall(
    scan: Path, refined: tuple[Path, dict], causal: Path
) -> None:
    """The offline mode (default) against the paper's causal one on the same views (a paired, McNemar
    test): the views only it finds outnumber those only the causal one finds by over two standard errors
    √(b + c) of that difference; precision not lower by more than two binomial standard errors."""
    out, summary = refined
    fb, cz = _views_found(out, scan), _views_found(causal, scan)
    assert np.isclose(fb.mean(), evaluate(out, scan).metrics["recall"])  # the matching of the evaluation
    b, c = int(np.sum(fb & ~cz)), int(np.sum(cz & ~fb))
    assert b - c > 2 * np.sqrt(b + c), (b, c, cz.mean(), fb.mean())
    p_fb, p_cz = evaluate(out, scan).metrics, evaluate(causal, scan).metrics
    se_precision = np.sqrt(p_cz["precision"] * (1 - p_cz["precision"]) / p_cz["counts"]["scored"])
    assert p_fb["precision"] > p_cz["precision"] - 2 * se_precision, (p_cz["precision"], p_fb["precision"])
    c = summary["counts"]
    assert c["reproposed_backward"] > 0 and c["tracks_backward"] > 0
    assert (
        c["reproposed"]
        == c["reproposed_forward"]
        + c["reproposed_backward"]
        - c["reproposals_paired"]
        - (c["reproposals_suppressed"])
    )
    # the same detections, and their track ids the forward pass's (merged tracks: a backward-only
    # re-proposal carries the id of a forward track)
    a = read_detections(out / "detections" / "detections.parquet", n_labels=80)
    b = read_detections(causal / "detections" / "detections.parquet", n_labels=80)
    key = {(f, s): t for f, s, t, k in zip(b.frame, b.source_det, b.track, b.kind, strict=True) if k == THING}
    detected = (a.kind == THING) & (a.source_det != NO_TRACK)
    tracks = [key[f, s] for f, s in zip(a.frame[detected], a.source_det[detected], strict=True)]
    np.testing.assert_array_equal(a.track[detected], tracks)
    assert set(a.track[(a.kind == THING) & ~detected]) <= set(b.track[b.kind == THING])
