"""A scan whose images are mostly gone fails (exit 2, the counts in one line, nothing written) instead of
running on with thousands of skipped frames: `max_skipped_share`, in validate and in a stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.io.scan_format import FRAMES_PARQUET
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.factories import make_scan

ROWS, PRESENT = 20_000, 70


def _mostly_missing(root: Path) -> Path:
    """A 70-frame factory scan whose frames.parquet lists 20 000 frames: rows 70… name absent images."""
    scan = make_scan(root, frames=PRESENT)
    path = scan / FRAMES_PARQUET
    table = pq.read_table(path)
    take = np.arange(ROWS) % PRESENT  # each new row copies a real row's pose and covariance
    rows = table.take(pa.array(take)).to_pydict()
    ids = np.arange(ROWS)
    rows["frame"] = ids.astype(np.int32)
    rows["timestamp"] = ids / 30.0
    for column in ("rgb", "depth"):
        rows[column] = [f"{column}/{i:06d}.png" for i in ids]
    pq.write_table(pa.Table.from_pydict(rows, schema=table.schema), path)
    return scan


def _problem(scan: Path, share: str = "0.5", first: str = "depth") -> str:
    """The error's problem; `first`: the first file found missing (stages without colour read depth)."""
    return (
        f"{ROWS - PRESENT} of {ROWS} frames are missing or broken (more than max_skipped_share {share});"
        f" first: frame {PRESENT}: {scan / first / f'{PRESENT:06d}.png'}: missing"
    )


def test_validate_gives_the_counts_in_one_line(tmp_path: Path) -> None:
    scan = _mostly_missing(tmp_path / "scan")
    before = snapshot(scan)
    result = run_cli("validate", scan)
    problem = _problem(scan, first="rgb")
    line = assert_one_line_error(result, scan / FRAMES_PARQUET, problem)
    assert line == f"error: {scan / FRAMES_PARQUET}: {problem}"
    assert snapshot(scan) == before


def test_a_stage_fails_before_reading_and_writes_nothing(tmp_path: Path) -> None:
    scan = _mostly_missing(tmp_path / "scan")
    out = tmp_path / "out"
    result = run_cli("floorplan", scan, out)
    line = assert_one_line_error(result, scan / FRAMES_PARQUET, _problem(scan))
    assert line == f"error: {scan / FRAMES_PARQUET}: {_problem(scan)}"
    assert snapshot(out) == {}


def test_the_share_is_a_configuration_key(tmp_path: Path) -> None:
    """--set raises the bar (the message gives the share in force) or is checked against [0, 1]."""
    scan = _mostly_missing(tmp_path / "scan")
    out = tmp_path / "out"
    result = run_cli("refine-poses", scan, out, "--set", "max_skipped_share=0.99")
    assert_one_line_error(result, scan / FRAMES_PARQUET, _problem(scan, "0.99"))
    result = run_cli("floorplan", scan, out, "--set", "max_skipped_share=1.5")
    assert_one_line_error(result, "--set", "max_skipped_share must be in [0, 1] (got 1.5)")
    assert snapshot(out) == {}
