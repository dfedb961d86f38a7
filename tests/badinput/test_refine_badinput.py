"""`semmap refine-detections` on inputs with one thing broken: exit 2, one line naming the file, no output."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipelines.io.detections import NO_MASK, NO_TRACK, THING, Detections, read_detections, write_detections
from pipelines.io.masks import PNG_1BIT, mask_name
from pipelines.io.scan_format import DETECTIONS_PARQUET
from tests.badinput.helpers import (
    Case,
    assert_one_line_error,
    edit_rows,
    garbage,
    remove,
    run_cli,
    set_row,
    snapshot,
    write_image,
)
from tests.factories import make_scan

W, H = 64, 48
FRAMES = 6


def _with_detections(scan: Path) -> Path:
    """One chair per frame with its mask, the same box in every frame (the camera barely moves)."""
    n = FRAMES
    (scan / "masks").mkdir()
    box = np.array([20.0, 10.0, 40.0, 30.0], np.float32)
    mask = np.zeros((H, W), np.uint8)
    mask[10:30, 20:40] = 255
    for f in range(n):
        assert cv2.imwrite(str(scan / mask_name(f, 0)), mask, PNG_1BIT)
    dets = Detections(
        frame=np.arange(n, dtype=np.int32),
        det=np.zeros(n, np.int32),
        label=np.full(n, "chair", object),
        label_index=np.zeros(n, np.int32),
        score=np.full(n, 0.8, np.float32),
        probs=np.tile(np.array([0.7, 0.2, 0.1], np.float32), (n, 1)),
        box=np.tile(box, (n, 1)),
        mask=np.array([mask_name(f, 0) for f in range(n)], object),
        kind=np.full(n, THING, object),
    )
    write_detections(scan / DETECTIONS_PARQUET, dets)
    return scan


def _edit(scan: Path, **columns: object) -> Path:
    """Rewrite detections.parquet with row 2's columns replaced."""
    path = scan / DETECTIONS_PARQUET
    dets = read_detections(path, n_labels=2)
    for name, value in columns.items():
        getattr(dets, name)[2] = value
    write_detections(path, dets)
    return path


def _mask(scan: Path) -> Path:
    return scan / mask_name(2, 0)


CASES = [
    Case("no detections", lambda s: remove(s / DETECTIONS_PARQUET), "missing: the scan has no detections"),
    Case("unreadable detections", lambda s: garbage(s / DETECTIONS_PARQUET), "unreadable detections"),
    Case("unknown frame", lambda s: _edit(s, frame=99), "frame 99 is not in frames.parquet"),
    Case("nan box", lambda s: _edit(s, box=np.nan), "row 2 (frame 2): box has NaN or infinite values"),
    Case(
        "inverted box",
        lambda s: _edit(s, box=[30, 10, 20, 30]),
        "row 2 (frame 2): box is inverted (x1 < x0 or y1 < y0): [30.0, 10.0, 20.0, 30.0]",
    ),
    Case(
        "negative probs",
        lambda s: _edit(s, probs=[-0.1, 0.6, 0.5]),
        "row 2 (frame 2): probs must be finite and in [0, 1]",
    ),
    Case("missing mask", lambda s: remove(_mask(s)), "missing mask file"),
    Case("corrupt mask", lambda s: garbage(_mask(s)), "unreadable mask image"),
    Case(
        "wrong mask size",
        lambda s: write_image(_mask(s), np.zeros((H, W + 1), np.uint8)),
        "mask must be 64×48",
    ),
    Case(
        "colour mask",
        lambda s: write_image(_mask(s), np.zeros((H, W, 3), np.uint8)),
        "mask must be single-channel, got 3 channels",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_refine_rejects_bad_input(case: Case, tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    bad = case.breaks(scan)
    before = snapshot(scan)
    out = tmp_path / "out"
    assert_one_line_error(run_cli("refine-detections", scan, out), bad, case.problem)
    assert not out.exists(), "nothing may be written, not even the parent folder"
    assert snapshot(scan) == before


@pytest.mark.parametrize(
    ("option", "problem"),
    [
        ("nope=1", "unknown key 'nope' (valid keys:"),
        ("iou_min=abc", "iou_min must be a number, got 'abc'"),
        ('depth="sometimes"', "depth must be one of 'auto', 'off'"),
    ],
)
def test_bad_configuration_is_one_line(option: str, problem: str, tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    out = tmp_path / "out"
    assert_one_line_error(run_cli("refine-detections", scan, out, "--set", option), "--set", problem)
    assert not out.exists()


def test_not_a_scan(tmp_path: Path) -> None:
    assert_one_line_error(run_cli("refine-detections", tmp_path / "nothing", tmp_path / "out"),
                          tmp_path / "nothing", "not a directory")  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_valid_input_refines(tmp_path: Path) -> None:
    """The corpus' starting point is valid: every failure above comes from the one broken thing."""
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    # the causal filter: the first frame's belief is its own detection's, the last one's the sharpest
    result = run_cli("refine-detections", scan, tmp_path / "out", "--preset", "causal", "--strict", "--json")
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    counts = json.loads(result.stdout)["counts"]
    assert counts["frames"] == FRAMES and counts["tracks"] == 1 and counts["matched"] == FRAMES - 1
    out = read_detections(tmp_path / "out" / "detections" / DETECTIONS_PARQUET, n_labels=2)
    assert np.all(out.mask != NO_MASK)
    assert out.probs[0, 0] == pytest.approx(0.7) and out.probs[-1, 0] > 0.9  # the filter sharpened it


def test_broken_frame_is_skipped_and_its_detections_pass_through(tmp_path: Path) -> None:
    scan = _with_detections(make_scan(tmp_path / "scan", FRAMES))
    nan_pose = np.full(16, np.nan).tolist()
    edit_rows(set_row(2, T_world_cam=nan_pose))(scan)
    out = tmp_path / "out"
    result = run_cli("refine-detections", scan, out, "--json")
    assert result.exit_code == 0, result.output
    assert "skipping frame 2" in result.stderr and "pose has NaN" in result.stderr
    summary = json.loads(result.stdout)
    assert summary["counts"]["skipped_frames"] == 1 and summary["counts"]["frames"] == FRAMES - 1
    dets = read_detections(out / "detections" / DETECTIONS_PARQUET, n_labels=2)
    row = np.flatnonzero(dets.frame == 2)
    assert len(row) == 1 and dets.track[row[0]] == NO_TRACK and dets.source_det[row[0]] == 0
    strict = run_cli("refine-detections", scan, tmp_path / "strict", "--strict")
    assert_one_line_error(strict, scan / "frames.parquet", "pose has NaN or infinite values")
    assert not (tmp_path / "strict").exists()
