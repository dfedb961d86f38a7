"""`semmap run` end to end on a tiny synthetic scan: every stage in order, metrics equal to the stand-alone
evaluation commands', reruns skipped, a configuration change redoing exactly the stages it reaches."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from semmap_cli.main import cli
from tests.integration.runner_scans import synth_scan

EXAMPLES = Path(__file__).resolve().parents[2] / "example_data"

PIPELINE = """name = "all"
stages = ["eval-objects", "eval-detections", "eval-floorplan", "objects", "floorplan", "refine-detections"]
[floorplan]
set = { max_depth_m = 4.5 }
"""


def invoke(*args: object) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.output


def run_json(pipeline: Path, scan: Path, out: Path) -> dict:
    code, text = invoke("run", pipeline, scan, out, "--json")
    assert code == 0, text
    return json.loads(text)


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return synth_scan(tmp_path_factory.mktemp("run") / "home", seed=5)


def test_run_executes_every_stage_once_and_its_metrics_are_the_evaluations(
    scan: Path, tmp_path: Path
) -> None:
    pipeline = tmp_path / "p.toml"
    pipeline.write_text(PIPELINE)
    out = tmp_path / "out"
    first = run_json(pipeline, scan, out)
    ran = [s["stage"] for s in first["stages"]]
    assert ran == [
        "refine-detections",
        "floorplan",
        "objects",
        "eval-floorplan",
        "eval-detections",
        "eval-objects",
    ]
    assert not any(s["skipped"] for s in first["stages"]) and first["error"] is None
    # rerun: everything up to date, the same metrics
    again = run_json(pipeline, scan, out)
    assert all(s["skipped"] for s in again["stages"])
    values = lambda r: [m[:3] for m in r["metrics"] if m[1] != "time_s"]  # noqa: E731
    assert values(again) == values(first)
    # a floor plan key changed: the floor plan, the object map (it reads the walls) and their evaluations redo
    pipeline.write_text(PIPELINE.replace("4.5", "4.0"))
    third = run_json(pipeline, scan, out)
    redone = {s["stage"] for s in third["stages"] if not s["skipped"]}
    assert redone == {"floorplan", "objects", "eval-floorplan", "eval-objects"}

    # the same numbers as the stand-alone evaluation commands on the same artifacts
    metrics = {(m[0], m[1]): m[2] for m in third["metrics"]}
    code, text = invoke("eval", "floorplan", out, scan, "--json")
    assert code == 0, text
    alone = json.loads(text)
    assert metrics["eval-floorplan", "walls.f1_50"] == pytest.approx(alone["walls"]["f1_50"])
    assert metrics["eval-floorplan", "thickness_mae_all_m"] == pytest.approx(alone["thickness_mae_all_m"])
    code, text = invoke("eval", "objects", out, scan, "--json")
    assert code == 0, text
    assert metrics["eval-objects", "box.ap_25"] == pytest.approx(json.loads(text)["box"]["ap_25"])
    code, text = invoke("eval", "detections", out, scan, "--json")
    assert code == 0, text
    assert metrics["eval-detections", "f1"] == pytest.approx(json.loads(text)["f1"])


def test_a_failing_stage_stops_the_run_with_its_one_line_error(scan: Path, tmp_path: Path) -> None:
    broken = tmp_path / "nogt"
    code, _ = invoke("synth", broken, "--preset", "tiny", "--frames", 8, "--width", 64, "--height", 48, "-q")
    assert code == 0
    (broken / "gt" / "floorplan.json").unlink()
    pipeline = tmp_path / "p.toml"
    pipeline.write_text('stages = ["floorplan", "eval-floorplan"]\n')
    result = CliRunner().invoke(cli, ["run", str(pipeline), str(broken), str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: eval-floorplan: ")
    assert str(broken / "gt" / "floorplan.json") in lines[0]
    assert (tmp_path / "out" / "floorplan" / "manifest.json").is_file()
    assert not (tmp_path / "out" / "eval" / "floorplan").exists()
    assert [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".")] == []


def _run_full(pipeline: Path, scan: Path, out: Path) -> dict:
    """`semmap run` of a pipeline with every stage; asserts every entry ran where it writes and the object
    maps read the refined detections."""
    result = run_json(pipeline, scan, out)
    assert result["error"] is None
    ran = [s["stage"] for s in result["stages"] if not s["skipped"]]
    entries = tomllib.loads(pipeline.read_text())["stages"]
    assert sorted(ran) == sorted(entries)
    written = {s["stage"]: s["out_dir"] for s in result["stages"]}
    assert written["refine-poses"] == str(out / "poses")  # the refined scan, which holds its manifest
    assert written["build-map"] == str(out / "localize_map")
    for folder, backend in (("objects", "boxes"), ("objects-voxels/objects", "voxels")):
        manifest = json.loads((out / folder / "manifest.json").read_text())
        assert manifest["config"]["backend"] == backend
        assert manifest["artifacts"]["detections"] == str(out / "detections" / "detections.parquet")
        assert manifest["artifacts"]["scan"] == str(out / "poses")  # the refined poses' working scan
    return result


def test_a_pipeline_with_every_stage_runs_on_home3(tmp_path: Path) -> None:
    """example_data/pipeline_full.toml on example_data/home3 (about 40 s on 2 cores)."""
    out = tmp_path / "out"
    result = _run_full(EXAMPLES / "pipeline_full.toml", EXAMPLES / "home3", out)
    metrics = {(m[0], m[1]) for m in result["metrics"]}
    for entry in ("eval-floorplan", "eval-detections", "eval-objects", "eval-objects-voxels"):
        assert any(stage == entry for stage, _ in metrics), entry
    assert ("eval-places", "mdp.final_accuracy") in metrics
    assert ("eval-localize", "recall_10cm_10deg") in metrics
    # the voxels entry is judged on its own map, the boxes entry on the boxes map
    judged = json.loads((out / "eval" / "objects-voxels" / "manifest.json").read_text())["inputs"]
    assert str(out / "objects-voxels" / "objects") in judged
    # rerun: every entry up to date, refine-poses' scan (OUT/poses) and build-map's map included
    again = run_json(EXAMPLES / "pipeline_full.toml", EXAMPLES / "home3", out)
    assert [s["stage"] for s in again["stages"] if not s["skipped"]] == []


@pytest.mark.real_data
def test_a_pipeline_with_every_stage_runs_on_the_kitchen(
    shared_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """example_data/pipeline_kitchen_full.toml on 7-Scenes, every 50th frame (under a minute)."""
    monkeypatch.setenv("SEMMAP_DATA_DIR", str(shared_data))
    text = (EXAMPLES / "pipeline_kitchen_full.toml").read_text()
    text = text.replace("stride = 10", "stride = 50").replace("frame_stride = 20", "frame_stride = 100")
    text = text.replace("frame_offset = 10", "frame_offset = 50")
    pipeline = tmp_path / "pipeline_kitchen_full.toml"
    pipeline.write_text(text.replace('"kitchen_places.json"', f'"{EXAMPLES / "kitchen_places.json"}"'))
    result = _run_full(pipeline, shared_data / "7scenes_redkitchen_1000", tmp_path / "out")
    assert {m[1] for m in result["metrics"] if m[0] == "eval-localize"} >= {"recall_5cm_5deg", "queries"}


def test_run_list_prints_every_stage_with_its_inputs_and_outputs() -> None:
    code, text = invoke("run", "--list", "--json")
    assert code == 0, text
    listed = {s["stage"]: s for s in json.loads(text)}
    assert {"refine-poses", "places", "plan-views", "build-map", "localize"} <= set(listed)
    assert {"eval-places", "eval-localize"} <= set(listed)
    assert [i["text"] for i in listed["objects"]["inputs"]] == [
        "scan", "detections? (else scan.detections)", "floorplan?"
    ]  # fmt: skip
    assert listed["refine-poses"]["outputs"] == ["scan"]
    code, text = invoke("run", "--list")
    assert code == 0 and "  localize: localize_map, scan → localize" in text
    code, text = invoke("run", "pipeline.toml")
    assert code == 2 and "PIPELINE, SCAN and OUT are required (or --list)" in text
