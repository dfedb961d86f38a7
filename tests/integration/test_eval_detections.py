"""`semmap eval detections` end to end on small synthetic scans (one scene, two detector presets)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.detections import HEADLINE_KEYS, evaluate
from pipelines.io.artifacts import StageOutput
from pipelines.io.config import resolve_config
from pipelines.io.detections import NO_TRACK, Detections, read_detections, write_detections
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC
from semmap_cli.main import cli

W, H = 160, 120
VGA = 640 * 480
STABLE_KEYS = {*HEADLINE_KEYS, "per_class", "counts", "config"}


@pytest.fixture(scope="module")
def scans(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same scene and drive, seen through the clean and the harsh simulated detector."""
    root = tmp_path_factory.mktemp("eval_det")
    out = {}
    for preset in ("clean", "harsh"):
        sets = [f"width={W}", f"height={H}", "frames=30", f"detector='{preset}'", "gt_points_per_m2=20.0"]
        synth_stage.run(
            synth_stage.Inputs(), root / preset, resolve_config(SPEC, PRESETS, "home3", overrides=sets)
        )
        out[preset] = root / preset
    return out


def _copy(scan: Path, dst: Path) -> Path:
    return Path(shutil.copytree(scan, dst, ignore=shutil.ignore_patterns("rgb", "depth", "masks")))


def _views(scan: Path) -> tuple[dict, list[str]]:
    """The truth's object views with each object's class, and the scan's label set."""
    vis = pq.read_table(scan / "gt" / "object_visibility.parquet").to_pydict()
    objects = pq.read_table(scan / "gt" / "objects.parquet").to_pydict()
    names = dict(zip(objects["instance"], objects["label"], strict=True))
    vis["label"] = [names[i] for i in vis["instance"]]
    return vis, json.loads((scan / "scan.json").read_text())["labels"]


def _truth_detections(scan: Path) -> Detections:
    """One detection per object view, with the view's true box and a one-hot class (`other` out of set)."""
    vis, labels = _views(scan)
    n, k = len(vis["frame"]), len(labels)
    index = np.array([labels.index(c) if c in labels else k for c in vis["label"]], np.int32)
    probs = np.zeros((n, k + 1), np.float32)
    probs[np.arange(n), index] = 1.0
    frame = np.array(vis["frame"], np.int32)
    return Detections(
        frame=frame,
        det=np.array([np.count_nonzero(frame[:i] == f) for i, f in enumerate(frame)], np.int32),
        label=np.array([[*labels, "other"][i] for i in index], dtype=object),
        label_index=index,
        score=np.ones(n, np.float32),
        probs=probs,
        box=np.array(vis["box"], np.float32),
        mask=np.full(n, "", dtype=object),
        kind=np.full(n, "thing", dtype=object),
    )


def test_clean_detector_is_near_perfect_and_harsh_clearly_worse(
    scans: dict[str, Path], tmp_path: Path
) -> None:
    clean = evaluate(scans["clean"], scans["clean"]).metrics
    harsh = evaluate(scans["harsh"], scans["harsh"]).metrics
    assert clean["counts"]["gt"] == harsh["counts"]["gt"] > 30  # the same scene and truth
    assert clean["precision"] >= 0.95 and clean["recall"] >= 0.95 and clean["ap_50"] >= 0.95
    assert clean["label_flip_rate"] <= 0.05
    for key in ("precision", "recall", "f1", "ap_50"):
        assert harsh[key] <= clean[key] - 0.3, key
    assert harsh["mean_entropy"] > clean["mean_entropy"] + 0.3
    assert harsh["label_flip_rate"] > clean["label_flip_rate"] + 0.1
    assert harsh["time_per_frame_s"] is None  # the simulated detector records no timing
    assert set(harsh) >= STABLE_KEYS
    # the per-class table adds up to the totals
    rows = harsh["per_class"].values()
    assert sum(r["tp"] for r in rows) == harsh["counts"]["tp"]
    assert sum(r["fp"] for r in rows) == harsh["counts"]["fp"]
    assert sum(r["gt"] for r in rows) == harsh["counts"]["gt"]


def test_truth_derived_detections_find_every_counted_object(scans: dict[str, Path], tmp_path: Path) -> None:
    scan = _copy(scans["harsh"], tmp_path / "truth")
    write_detections(scan / "detections.parquet", _truth_detections(scan))
    meta = json.loads((scan / "scan.json").read_text())
    (scan / "scan.json").write_text(json.dumps({**meta, "detections": {"time_per_frame_s": 0.05}}))
    config = {"min_visible_area_px": 1500.0, "min_visible_fraction": 0.5}  # some views become ignored
    r = evaluate(scan, scan, config).metrics
    assert r["recall"] == 1.0 and r["precision"] == 1.0 and r["ap_50"] == pytest.approx(1.0)
    assert r["mean_entropy"] == pytest.approx(0.0, abs=1e-6) and r["label_flip_rate"] == 0.0
    # the ignored views, counted here from the files with the documented rule
    vis, labels = _views(scan)
    inset = np.array([c in labels for c in vis["label"]])
    small = np.array(vis["visible_area"]) < 1500.0 * W * H / VGA
    hidden = np.array(vis["visible_fraction"]) < 0.5
    assert r["counts"]["gt_ignored"] == int((inset & (small | hidden)).sum()) > 0
    assert r["counts"]["gt"] == int((inset & ~(small | hidden)).sum())
    assert r["counts"]["ignored_detections"] == r["counts"]["gt_ignored"]
    assert r["counts"]["scored_other"] == r["counts"]["gt_out_of_set"] == int((~inset).sum())
    assert r["config"]["min_visible_area_px"] == 1500.0
    assert r["time_per_frame_s"] == 0.05  # scan.json `detections` records how they were made


def _refine_output(scan: Path, out: Path) -> Path:
    """A refine-detections output: the scan's detections with tracks (the objects) and source_det."""
    k = len(json.loads((scan / "scan.json").read_text())["labels"])
    dets = read_detections(scan / "detections.parquet", n_labels=k)
    truth = pq.read_table(scan / "gt" / "detections_truth.parquet").column("instance").to_numpy()
    dets.track = np.where(truth > 0, truth, NO_TRACK).astype(np.int32)
    dets.source_det = dets.det.copy()
    with StageOutput(out, "detections", {}, inputs=[scan]) as st:
        write_detections(st.dir / "detections.parquet", dets)
        st.timings_s["per_frame"] = 0.0123
    return out


def test_refine_output_with_and_without_truth(scans: dict[str, Path], tmp_path: Path) -> None:
    scan = scans["harsh"]
    out = _refine_output(scan, tmp_path / "out")
    for pred in (out, out / "detections"):
        r = evaluate(pred, scan).metrics
        assert r["pred"]["kind"] == "refine" and r["time_per_frame_s"] == 0.0123
        assert r["precision"] == evaluate(scan, scan).metrics["precision"]  # the same rows
        # same labels as the input along the same tracks
        assert r["label_flip_rate_source"] == r["label_flip_rate_tracks"] > 0
    # a scan without truth (real data): the PRED's tracks are all there is
    bare = _copy(scan, tmp_path / "bare")
    shutil.rmtree(bare / "gt")
    r = evaluate(out, bare).metrics
    assert r["precision"] is None and r["ap_50"] is None and r["per_class"] == {}
    assert r["flip_tracks"] == "pred" and r["label_flip_rate"] == r["label_flip_rate_tracks"] is not None
    assert r["mean_entropy"] is None and r["mean_entropy_all"] > 0


def test_cli_writes_the_report_and_prints_json(scans: dict[str, Path], tmp_path: Path) -> None:
    scan = _copy(scans["harsh"], tmp_path / "scan")
    res = CliRunner().invoke(
        cli, ["eval", "detections", str(scan), str(scan), "--set", "score_min=0.5", "--json"]
    )
    assert res.exit_code == 0, res.output
    printed = json.loads(res.stdout)
    written = json.loads((scan / "eval" / "detections" / "report.json").read_text())
    assert printed == written and written["config"]["score_min"] == 0.5
    assert set(written) >= STABLE_KEYS
    md = (scan / "eval" / "detections" / "report.md").read_text()
    assert "| `ap_50` |" in md and "| per_class | gt | tp | fp | fn |" in md
    # the written per-item matches give the report's counts
    outcome = pq.read_table(scan / "eval" / "detections" / "matches.parquet").column("outcome").to_pylist()
    c = written["counts"]
    assert [outcome.count(k) for k in ("tp", "fp", "fn", "ignored")] == [
        c["tp"], c["fp"], c["fn"], c["ignored_detections"]
    ]  # fmt: skip
    res = CliRunner().invoke(cli, ["eval", "detections", str(scan), str(scan)])
    assert res.exit_code == 0 and "label_flip_rate" in res.stdout
