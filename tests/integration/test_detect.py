"""`semmap detect` end to end on a copy of the synthetic example scan (stuff rows from its simulated
panoptic detector, COCO labels) and on a scan without labels: the table it writes, the stuff it keeps,
batching, atomic replacement and Ctrl-C. Uses the shipped ONNX models (../shared/data/models)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner, Result

from pipelines.detections import detect_stage
from pipelines.detections.depth_masks import pixel_range
from pipelines.io.detections import STUFF, THING, read_detections
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from semmap_cli.main import cli
from tests.badinput.helpers import snapshot
from tests.factories import make_scan

pytestmark = pytest.mark.real_data

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "example_data" / "home3"
FRAMES = 12
YOLOX = "models/yolox_nano/yolox_nano.onnx"


def semmap(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def detect(scan: Path, shared_data: Path, *extra: str) -> Result:
    return semmap("detect", scan, "--model", shared_data / YOLOX, "--arch", "yolox", *extra)


@pytest.fixture
def home(tmp_path: Path) -> Path:
    """The example scan's first FRAMES frames (and their detections), copied."""
    scan = tmp_path / "home"
    shutil.copytree(EXAMPLE, scan)
    frames = pq.read_table(scan / FRAMES_PARQUET).slice(0, FRAMES)
    pq.write_table(frames, scan / FRAMES_PARQUET)
    dets = pq.read_table(scan / DETECTIONS_PARQUET)
    pq.write_table(dets.filter(pc.less(dets.column("frame"), FRAMES)), scan / DETECTIONS_PARQUET)
    return scan


def test_detect_writes_things_and_keeps_the_stuff(home: Path, shared_data: Path) -> None:
    before = read_detections(home / DETECTIONS_PARQUET)
    old_stuff = before.select(np.flatnonzero(before.kind == STUFF))
    stuff_png = {
        (f, lab): (home / m).read_bytes()
        for f, lab, m in zip(old_stuff.frame, old_stuff.label, old_stuff.mask, strict=True)
    }
    result = detect(home, shared_data, "--preset", "recall", "--json")
    assert result.exit_code == 0, result.output
    counts = json.loads(result.stdout)["counts"]
    scan = Scan.open(home)
    k = len(scan.meta.labels)
    dets = read_detections(scan.detections_path, n_labels=k)
    things, stuff = dets.kind == THING, dets.kind == STUFF
    assert counts["things"] == things.sum() > 0 and counts["stuff_kept"] == stuff.sum() == len(old_stuff)
    assert set(dets.kind) == {THING, STUFF}
    # per frame: things 0…n−1 by descending score, then the stuff rows
    for rows in dets.by_frame().values():
        np.testing.assert_array_equal(dets.det[rows], np.arange(len(rows)))
        t = rows[dets.kind[rows] == THING]
        assert (np.diff(dets.score[t]) <= 0).all()
        assert (dets.kind[rows][: len(t)] == THING).all()
    # the probability vector: K + 1 entries summing to 1; label = its argmax
    assert dets.probs.shape == (len(dets), k + 1)
    np.testing.assert_allclose(dets.probs.sum(axis=1), 1.0, atol=1e-5)
    names = np.array([*scan.meta.labels, "other"], dtype=object)
    np.testing.assert_array_equal(dets.label[things], names[dets.probs[things].argmax(axis=1)])
    np.testing.assert_array_equal(dets.label_index[things], dets.probs[things].argmax(axis=1))
    assert (dets.label_index[stuff] == -1).all() and (dets.probs[stuff][:, -1] == 1).all()
    # stuff masks are the old files (renamed after the frame's things); thing masks lie in their boxes
    for r in np.flatnonzero(stuff):
        assert (home / dets.mask[r]).read_bytes() == stuff_png[dets.frame[r], dets.label[r]]
    for r in np.flatnonzero(things):
        mask = cv2.imread(str(home / dets.mask[r]), cv2.IMREAD_UNCHANGED)
        assert mask.shape == (scan.camera.height, scan.camera.width) and set(np.unique(mask)) <= {0, 255}
        u0, v0, u1, v1 = pixel_range(dets.box[r])
        assert mask.any() and not mask.sum() - mask[v0:v1, u0:u1].sum()
    assert sorted(p.name for p in (home / "masks").iterdir()) == sorted(Path(m).name for m in dets.mask)
    assert [p.name for p in home.iterdir() if p.name.startswith(".")] == []
    report = json.loads(semmap("validate", home, "--json").stdout)
    assert report["valid"], report


def test_batches_give_the_same_detections(home: Path, shared_data: Path, tmp_path: Path) -> None:
    other = tmp_path / "batched"
    shutil.copytree(home, other)
    assert detect(home, shared_data, "--preset", "recall").exit_code == 0
    assert detect(other, shared_data, "--preset", "recall", "--batch", "5").exit_code == 0
    a, b = read_detections(home / DETECTIONS_PARQUET), read_detections(other / DETECTIONS_PARQUET)
    np.testing.assert_array_equal(a.label, b.label)
    np.testing.assert_allclose(a.score, b.score, atol=1e-5)
    np.testing.assert_allclose(a.box, b.box, atol=1e-3)


def test_a_rerun_replaces_the_things(home: Path, shared_data: Path) -> None:
    assert detect(home, shared_data, "--preset", "recall").exit_code == 0
    first = read_detections(home / DETECTIONS_PARQUET)
    assert detect(home, shared_data, "--score-min", "0.5").exit_code == 0
    second = read_detections(home / DETECTIONS_PARQUET)
    assert (second.kind == STUFF).sum() == (first.kind == STUFF).sum()
    assert (second.kind == THING).sum() < (first.kind == THING).sum()
    assert (second.score[second.kind == THING] >= 0.5).all()
    assert Scan.open(home).meta.detections["score_min"] == 0.5


def test_out_is_a_new_scan_and_force_replaces_it(home: Path, shared_data: Path, tmp_path: Path) -> None:
    """With OUT, SCAN stays as it was; OUT holds the new detections and links SCAN's other entries, so it
    validates and reads as a scan. An unchanged rerun is skipped; a changed one refuses an existing OUT
    unless --force."""
    before = snapshot(home)
    out = tmp_path / "detected"
    assert detect(home, shared_data, out).exit_code == 0
    assert snapshot(home) == before
    assert (out / FRAMES_PARQUET).is_symlink() and not (out / DETECTIONS_PARQUET).is_symlink()
    assert semmap("validate", out).exit_code == 0
    dets = read_detections(out / DETECTIONS_PARQUET)
    assert (dets.kind == THING).sum() > 0 and all((out / m).is_file() for m in dets.mask if m)
    assert Scan.open(out).meta.detections["arch"] == "yolox"
    assert "up to date, skipped" in detect(home, shared_data, out).stdout
    again = detect(home, shared_data, out, "--score-min", "0.5")
    assert again.exit_code == 2 and "already exists (use --force to replace it)" in again.stderr
    assert detect(home, shared_data, out, "--force", "--score-min", "0.5").exit_code == 0
    assert Scan.open(out).meta.detections["score_min"] == 0.5


def test_a_scan_without_labels_gets_the_models(tmp_path: Path, shared_data: Path) -> None:
    scan = make_scan(tmp_path / "plain", frames=3, width=96, height=64)
    meta = json.loads((scan / "scan.json").read_text())
    meta["labels"] = []
    (scan / "scan.json").write_text(json.dumps(meta))
    result = detect(scan, shared_data, "--json")
    assert result.exit_code == 0, result.output
    labels = Scan.open(scan).meta.labels
    assert len(labels) == 80 and labels[60] == "dining table"
    assert json.loads(result.stdout)["counts"]["labels_from"] == "model"


def test_ctrl_c_leaves_the_scan_as_it_was(home: Path, shared_data: Path, monkeypatch) -> None:
    before = snapshot(home)
    calls = []

    def interrupted(self, frames):
        calls.append(len(frames))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(self, frames)

    original = detect_stage.FrameDetector.process
    monkeypatch.setattr(detect_stage.FrameDetector, "process", interrupted)
    result = detect(home, shared_data)
    assert result.exit_code == 130
    assert "interrupted; nothing was written" in result.stderr
    assert snapshot(home) == before
