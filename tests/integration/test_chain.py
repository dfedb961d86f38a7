"""Stages chained through artifacts: objects (both backends) and floorplan read the detections of an
upstream refine-detections (`--detections`, and in a `semmap run` pipeline automatically), their masks
from the refined table's folder, and their manifests name the detections they read."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipelines.io.detections import NO_MASK, THING, read_detections
from semmap_cli.main import cli
from tests.integration.runner_scans import synth_scan


def invoke(*args: object) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.output


def manifest(stage_dir: Path) -> dict:
    return json.loads((stage_dir / "manifest.json").read_text())


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return synth_scan(tmp_path_factory.mktemp("chain") / "home", seed=5)


@pytest.fixture(scope="module")
def refined(scan: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """OUT of refine-detections on the scan, with the scan's own masks/ removed from a copy of it."""
    out = tmp_path_factory.mktemp("chain-out")
    code, text = invoke("refine-detections", scan, out, "-q")
    assert code == 0, text
    return out


@pytest.fixture(scope="module")
def scan_without_masks(scan: Path, refined: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scan with its masks/ gone: whatever still finds masks reads them from OUT/detections/masks."""
    copy = tmp_path_factory.mktemp("chain-copy") / "home"
    shutil.copytree(scan, copy)
    shutil.rmtree(copy / "masks")
    return copy


def test_objects_read_refined_detections_and_their_masks_from_the_refined_folder(
    scan_without_masks: Path, refined: Path, tmp_path: Path
) -> None:
    table = refined / "detections" / "detections.parquet"
    dets = read_detections(table)
    things = int((dets.kind == THING).sum())
    assert (dets.mask != NO_MASK).any()
    for backend, given in (("boxes", refined), ("voxels", refined / "detections")):  # OUT or OUT/detections
        out = tmp_path / backend
        code, text = invoke(
            "objects", scan_without_masks, out, "--backend", backend, "--detections", given, "--json"
        )
        assert code == 0, text
        m = manifest(out / "objects")
        assert m["artifacts"]["detections"] == str(table.absolute())
        assert m["artifacts"]["scan"] == str(scan_without_masks.absolute())
        assert m["counts"]["detections"] == things
        assert str((refined / "detections").absolute()) in m["inputs"]


def test_floorplan_reads_the_wall_masks_of_refined_detections(
    scan_without_masks: Path, refined: Path, tmp_path: Path
) -> None:
    code, text = invoke("floorplan", scan_without_masks, tmp_path, "--detections", refined, "--json")
    assert code == 0, text
    m = manifest(tmp_path / "floorplan")
    assert m["counts"]["wall_mask"] is True
    assert m["artifacts"]["detections"] == str((refined / "detections" / "detections.parquet").absolute())


def test_the_detections_source_is_part_of_the_fingerprint(scan: Path, refined: Path, tmp_path: Path) -> None:
    code, text = invoke("objects", scan, tmp_path, "--json")
    assert code == 0, text
    assert manifest(tmp_path / "objects")["artifacts"]["detections"] == str(
        (scan / "detections.parquet").absolute()
    )
    code, text = invoke("objects", scan, tmp_path, "--detections", refined, "--json")
    assert code == 0, text
    assert json.loads(text)["skipped"] is False  # other detections: redone, not up to date


def test_detections_that_are_not_there_are_one_error_naming_the_folder(scan: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        cli, ["objects", str(scan), str(tmp_path / "o"), "--detections", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert f"{tmp_path}: no detections.parquet here nor in detections/" in result.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("refine", [True, False])
def test_a_pipeline_feeds_objects_and_floorplan_the_refined_detections_when_it_refines(
    scan: Path, tmp_path: Path, refine: bool
) -> None:
    stages = ["objects", "floorplan", *(["refine-detections"] if refine else [])]
    pipeline = tmp_path / "p.toml"
    pipeline.write_text(f"stages = {json.dumps(stages)}\n")
    out = tmp_path / "out"
    code, text = invoke("run", pipeline, scan, out, "--json")
    assert code == 0, text
    ran = [s["stage"] for s in json.loads(text)["stages"]]
    expected = out / "detections" / "detections.parquet" if refine else scan / "detections.parquet"
    for stage in ("objects", "floorplan"):
        assert manifest(out / stage)["artifacts"]["detections"] == str(expected.absolute()), stage
    if refine:
        assert ran.index("refine-detections") < ran.index("floorplan") < ran.index("objects")
        assert manifest(out / "objects")["counts"]["detections"] == int(
            (read_detections(expected).kind == THING).sum()
        )
