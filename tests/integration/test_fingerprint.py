"""Outputs written into an input folder are not inputs: a stage whose OUT is its SCAN, and evaluations
writing into SCAN/eval/, leave the scan's input fingerprint unchanged, while real input changes still
rerun the stage."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from pipelines.io.artifacts import fingerprint_inputs
from tests.badinput.helpers import frame_file, run_cli


@pytest.fixture(scope="module")
def master(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("fingerprint") / "scan"
    assert run_cli("synth", root, "--preset", "tiny", "--frames", "12", "-q").exit_code == 0
    return root


@pytest.fixture
def scan(master: Path, tmp_path: Path) -> Path:
    """A fresh copy of the scan, times kept (images count by modification time)."""
    return Path(shutil.copytree(master, tmp_path / "scan"))


def _floorplan(scan: Path, out: Path) -> dict:
    result = run_cli("floorplan", scan, out, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_floorplan_into_its_own_scan_is_up_to_date_the_second_time(scan: Path) -> None:
    before = fingerprint_inputs([scan])
    assert _floorplan(scan, scan)["skipped"] is False
    assert fingerprint_inputs([scan]) == before
    assert _floorplan(scan, scan)["skipped"] is True


def test_an_evaluation_written_into_the_scan_does_not_rerun_the_stage(scan: Path) -> None:
    assert _floorplan(scan, scan)["skipped"] is False
    result = run_cli("eval", "floorplan", scan, scan, "-q")
    assert result.exit_code == 0, result.output
    assert (scan / "eval" / "floorplan" / "report.json").is_file()
    assert _floorplan(scan, scan)["skipped"] is True


def test_a_real_input_change_still_reruns(scan: Path) -> None:
    assert _floorplan(scan, scan)["skipped"] is False
    depth = frame_file(scan, "depth", 3)
    st = depth.stat()
    os.utime(depth, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert _floorplan(scan, scan)["skipped"] is False
    assert _floorplan(scan, scan)["skipped"] is True


def test_what_the_fingerprint_skips_and_what_it_keeps(tmp_path: Path) -> None:
    root = tmp_path / "input"
    (root / "gt").mkdir(parents=True)
    (root / "scan.json").write_text("{}")
    (root / "gt" / "manifest.json").write_text('{"not": "a stage"}')  # real input: no `stage` key
    base = fingerprint_inputs([root])

    def changes(path: str, text: str) -> bool:
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(text)
        return fingerprint_inputs([root]) != base

    assert not changes("eval/floorplan/report.json", "{}")
    assert not changes("floorplan/manifest.json", '{"stage": "floorplan"}')
    assert not changes("floorplan/walls.parquet", "new walls")
    assert not changes("runs/a/objects/manifest.json", '{"stage": "objects"}')  # OUT below the scan
    assert changes("gt/eval/report.json", "{}")  # only the top-level eval/ is a report folder
    # a stage folder given as the input itself (places reading MAP/floorplan) is fully counted
    stage = root / "floorplan"
    before = fingerprint_inputs([stage])
    (stage / "walls.parquet").write_text("other walls")
    assert fingerprint_inputs([stage]) != before
