"""A scan with many broken frames: the terminal shows the first 20 warnings and one summary line,
--json and the manifest the first 20 with the total, and OUT/<stage>/warnings.txt all of them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipelines.io.artifacts import read_manifest
from pipelines.io.stage import SHOWN_WARNINGS, WARNINGS_FILE
from tests.badinput.helpers import frame_file, garbage, run_cli

BROKEN = 25
# 25 of 30 broken is past the default max_skipped_share (0.5): allowed here, where the warnings are the point
MOST_BROKEN_OK = ("--set", "max_skipped_share=1")


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 frames, frames 1…25 with garbage depth images."""
    root = tmp_path_factory.mktemp("warnings") / "scan"
    assert run_cli("synth", root, "--preset", "tiny", "--frames", "30", "-q").exit_code == 0
    for i in range(1, BROKEN + 1):
        garbage(frame_file(root, "depth", i))
    return root


def test_warnings_past_the_first_20_are_summarized(scan: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run_cli("floorplan", scan, out, *MOST_BROKEN_OK)
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    full = out / "floorplan" / WARNINGS_FILE
    assert len(lines) == SHOWN_WARNINGS + 1, lines
    assert all(line.startswith("warning: ") for line in lines)
    assert str(frame_file(scan, "depth", 1)) in lines[0]
    assert str(frame_file(scan, "depth", SHOWN_WARNINGS)) in lines[SHOWN_WARNINGS - 1]
    assert lines[-1] == f"warning: ... and {BROKEN - SHOWN_WARNINGS} more (all {BROKEN} in {full})"

    listed = full.read_text().splitlines()
    assert len(listed) == BROKEN
    assert listed[0].startswith(f"skipped frame 1: {frame_file(scan, 'depth', 1)}: ")
    manifest = read_manifest(out / "floorplan")
    assert manifest["warnings"] == listed[:SHOWN_WARNINGS]
    assert manifest["warnings_total"] == BROKEN and manifest["warnings_file"] == WARNINGS_FILE
    assert manifest["counts"]["skipped_frames"] == BROKEN


@pytest.mark.parametrize("rerun", [False, True], ids=["fresh", "up-to-date"])
def test_json_carries_the_first_20_the_total_and_the_file(rerun: bool, scan: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    if rerun:
        assert run_cli("floorplan", scan, out, *MOST_BROKEN_OK, "-q").exit_code == 0
    result = run_cli("floorplan", scan, out, *MOST_BROKEN_OK, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    full = out / "floorplan" / WARNINGS_FILE
    assert summary["skipped"] is rerun
    assert summary["warnings"] == full.read_text().splitlines()[:SHOWN_WARNINGS]
    assert summary["warnings_total"] == BROKEN and summary["warnings_file"] == str(full)
    # --json draws no bar, but warnings still go to stderr, summarized the same way (none when skipped)
    assert len(result.stderr.splitlines()) == (0 if rerun else SHOWN_WARNINGS + 1)


def test_quiet_prints_no_warning(scan: Path, tmp_path: Path) -> None:
    result = run_cli("floorplan", scan, tmp_path / "out", *MOST_BROKEN_OK, "-q")
    assert result.exit_code == 0 and result.stderr == ""
