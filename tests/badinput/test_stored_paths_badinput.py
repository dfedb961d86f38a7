"""Stored paths that leave the scan folder (frames.parquet rgb/depth, detections.parquet mask) are refused
by every stage, naming the table and the row; symlinks inside the scan (`import --link`) keep working."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipelines.io.detections import STUFF, THING, Detections, write_detections
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from tests.badinput.helpers import (
    assert_one_line_error,
    edit_rows,
    make_redwood_source,
    run_cli,
    set_row,
    snapshot,
)
from tests.factories import make_scan

FRAMES = 4
LEAVES = "leaves the scan folder (stored paths are relative, without '..')"


def _with_detections(scan: Path, mask: str) -> Path:
    """A chair (thing) and a wall (stuff) in every frame; the wall of frame 2 has `mask` as its path."""
    n = 2 * FRAMES
    frame = np.repeat(np.arange(FRAMES, dtype=np.int32), 2)
    masks = [f"masks/{f:06d}_{d:03d}.png" for f in range(FRAMES) for d in range(2)]
    masks[5] = mask
    dets = Detections(
        frame=frame,
        det=np.tile(np.arange(2, dtype=np.int32), FRAMES),
        label=np.array(["chair", "wall"] * FRAMES, object),
        label_index=np.array([0, -1] * FRAMES, np.int32),
        score=np.array([0.8, 1.0] * FRAMES, np.float32),
        probs=np.tile(np.array([[0.7, 0.2, 0.1], [0, 0, 1]], np.float32), (FRAMES, 1)),
        box=np.tile(np.array([10, 10, 30, 30], np.float32), (n, 1)),
        mask=np.array(masks, object),
        kind=np.array([THING, STUFF] * FRAMES, object),
    )
    write_detections(scan / DETECTIONS_PARQUET, dets)
    return scan / DETECTIONS_PARQUET


@pytest.mark.parametrize(
    ("stage", "column", "stored"),
    [
        ("floorplan", "depth", "/etc/passwd"),
        ("refine-poses", "depth", "../x.png"),
        ("detect", "rgb", "/etc/hosts"),
    ],
)
def test_stages_refuse_frame_paths_outside_the_scan(
    tmp_path: Path, stage: str, column: str, stored: str
) -> None:
    scan = make_scan(tmp_path / "scan", frames=FRAMES)
    edit_rows(set_row(2, **{column: stored}))(scan)
    out = tmp_path / "out"
    before = snapshot(scan)
    args = ("--model", tmp_path / "m.onnx", "--arch", "yolox") if stage == "detect" else (out,)
    result = run_cli(stage, scan, *args)
    problem = f"row 2 (frame 2): {column} path {stored!r} {LEAVES}"
    assert assert_one_line_error(result, scan / FRAMES_PARQUET, problem) == (
        f"error: {scan / FRAMES_PARQUET}: {problem}"
    )
    assert not out.exists() and snapshot(scan) == before


@pytest.mark.parametrize("stage", ["floorplan", "refine-detections", "objects"])
def test_stages_refuse_mask_paths_outside_the_scan(tmp_path: Path, stage: str) -> None:
    """floorplan reads the wall masks itself; the others through the detections reader."""
    scan = make_scan(tmp_path / "scan", frames=FRAMES)
    table = _with_detections(scan, "../../secret.png")
    out = tmp_path / "out"
    before = snapshot(scan)
    problem = f"row 5 (frame 2): mask path '../../secret.png' {LEAVES}"
    line = assert_one_line_error(run_cli(stage, scan, out), table, problem)
    assert line == f"error: {table}: {problem}"
    assert not out.exists() and snapshot(scan) == before


def test_a_linked_import_validates_and_reads(tmp_path: Path) -> None:
    """`import --link` stores relative paths inside the scan and makes them symlinks to the dataset."""
    src = make_redwood_source(tmp_path / "src", 5)
    scan = tmp_path / "scan"
    result = run_cli("import", "redwood", src, scan, "--link", "--set", "fx=57.6", "--set", "fy=57.6")
    assert result.exit_code == 0, result.output
    opened = Scan.open(scan)
    assert all(not Path(p).is_absolute() and (scan / p).is_symlink() for p in opened.rgb_paths)
    result = run_cli("validate", scan)
    assert result.exit_code == 0, result.output
    assert len(list(opened.iter_frames())) == 5
