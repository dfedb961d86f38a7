"""`semmap objects` on inputs with one thing broken: exit 2, one line naming the file, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipelines.io.detections import THING, Detections, read_detections, write_detections
from pipelines.io.masks import PNG_1BIT, mask_name
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET
from tests.badinput.helpers import (
    Case,
    assert_one_line_error,
    edit_rows,
    garbage,
    remove,
    run_cli,
    set_row,
    snapshot,
    write_text,
)
from tests.factories import make_scan

W, H = 64, 48
FRAMES = 6


def _with_detections(scan: Path) -> Path:
    """A `chair` detected in every frame over the same patch of the wall the camera faces."""
    (scan / "masks").mkdir(exist_ok=True)
    mask = np.zeros((H, W), np.uint8)
    mask[10:30, 20:40] = 255
    for f in range(FRAMES):
        assert cv2.imwrite(str(scan / mask_name(f, 0)), mask, PNG_1BIT)
    n = FRAMES
    dets = Detections(
        frame=np.arange(n, dtype=np.int32), det=np.zeros(n, np.int32), label=np.full(n, "chair", object),
        label_index=np.zeros(n, np.int32), score=np.full(n, 0.8, np.float32),
        probs=np.tile(np.array([0.7, 0.2, 0.1], np.float32), (n, 1)),
        box=np.tile(np.array([20.0, 10.0, 40.0, 30.0], np.float32), (n, 1)),
        mask=np.array([mask_name(f, 0) for f in range(n)], object), kind=np.full(n, THING, object),
    )  # fmt: skip
    write_detections(scan / DETECTIONS_PARQUET, dets)
    return scan


def _edit(scan: Path, **columns: object) -> Path:
    path = scan / DETECTIONS_PARQUET
    dets = read_detections(path, n_labels=2)
    for name, value in columns.items():
        getattr(dets, name)[2] = value
    write_detections(path, dets)
    return path


def _no_depth(rows: list[dict]) -> None:
    for r in rows:
        r["depth"] = None


CASES = [
    Case(
        "no detections", lambda s: remove(s / DETECTIONS_PARQUET), "missing: the object map needs detections"
    ),
    Case("unreadable detections", lambda s: garbage(s / DETECTIONS_PARQUET), "unreadable detections"),
    Case("unknown frame", lambda s: _edit(s, frame=99), "frame 99 is not in frames.parquet"),
    Case("nan box", lambda s: _edit(s, box=np.nan), "row 2 (frame 2): box has NaN or infinite values"),
    Case("missing mask", lambda s: remove(s / mask_name(2, 0)), "missing mask file"),
    Case("corrupt mask", lambda s: garbage(s / mask_name(2, 0)), "unreadable mask image"),
    Case(
        "no depth",
        lambda s: edit_rows(_no_depth)(s),
        "the object map needs depth images",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_objects_rejects_bad_input(case: Case, tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    bad = case.breaks(scan)
    before = snapshot(scan)
    out = tmp_path / "out"
    assert_one_line_error(run_cli("objects", scan, out), bad, case.problem)
    assert not out.exists(), "nothing may be written, not even the parent folder"
    assert snapshot(scan) == before


def _first_map(tmp_path: Path) -> tuple[Path, Path]:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    result = run_cli("objects", scan, tmp_path / "first")
    assert result.exit_code == 0, result.output
    return scan, tmp_path / "first"


@pytest.mark.parametrize(
    ("breaks", "problem"),
    [
        (lambda m: remove(m / "objects" / "objects.parquet"), "missing (expected the objects.parquet"),
        (lambda m: garbage(m / "objects" / "objects.parquet"), "unreadable objects table"),
    ],
)
def test_a_bad_earlier_map_is_one_line(breaks, problem: str, tmp_path: Path) -> None:
    scan, first = _first_map(tmp_path)
    bad = breaks(first)
    out = tmp_path / "second"
    assert_one_line_error(run_cli("objects", scan, out, "--map", first), bad, problem)
    assert not out.exists()


def test_an_earlier_map_of_another_label_set_is_refused(tmp_path: Path) -> None:
    scan, first = _first_map(tmp_path)
    meta = json.loads((scan / "scan.json").read_text())
    meta["labels"] = ["chair", "table", "cup"]
    write_text(scan / "scan.json", json.dumps(meta))
    dets = read_detections(scan / DETECTIONS_PARQUET, n_labels=2)
    dets.probs = np.hstack([dets.probs[:, :2], np.zeros((FRAMES, 1), np.float32), dets.probs[:, 2:]])
    write_detections(scan / DETECTIONS_PARQUET, dets)
    out = tmp_path / "second"
    result = run_cli("objects", scan, out, "--map", first)
    assert_one_line_error(result, first / "objects" / "objects.parquet", "another label set")
    assert not out.exists()


@pytest.mark.parametrize(
    ("option", "problem"),
    [
        ("nope=1", "unknown key 'nope' (valid keys:"),
        ("score_min=abc", "score_min must be a number, got 'abc'"),
        ('association="nearest"', "association must be one of 'corners', 'iou'"),
    ],
)
def test_bad_configuration_is_one_line(option: str, problem: str, tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    out = tmp_path / "out"
    assert_one_line_error(run_cli("objects", scan, out, "--set", option), "--set", problem)
    assert not out.exists()


def test_unknown_backend_or_preset_is_a_usage_error(tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    for args in (("--backend", "meshes"), ("--preset", "fast")):
        result = run_cli("objects", scan, tmp_path / "out", *args)
        assert result.exit_code == 2 and "Invalid value" in result.output
    assert not (tmp_path / "out").exists()


def test_valid_input_maps_and_a_broken_frame_is_skipped(tmp_path: Path) -> None:
    """The corpus' starting point is valid: one object, seen in every frame."""
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    result = run_cli("objects", scan, tmp_path / "out", "--strict", "--json")
    assert result.exit_code == 0, result.output
    counts = json.loads(result.stdout)["counts"]
    assert counts["frames"] == FRAMES and counts["objects"] == 1 and counts["observations"] == FRAMES
    edit_rows(set_row(2, T_world_cam=np.full(16, np.nan).tolist()))(scan)
    result = run_cli("objects", scan, tmp_path / "skip", "--json")
    assert result.exit_code == 0 and "pose has NaN" in result.stderr
    assert json.loads(result.stdout)["counts"]["skipped_frames"] == 1
    strict = run_cli("objects", scan, tmp_path / "strict", "--strict")
    assert_one_line_error(strict, scan / FRAMES_PARQUET, "pose has NaN or infinite values")
    assert not (tmp_path / "strict").exists()
