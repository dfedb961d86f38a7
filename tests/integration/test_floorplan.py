"""`semmap floorplan` and `semmap eval floorplan` end to end on a small synthetic home."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.io.tables.floorplan import OPENINGS, ROOMS, WALLS
from semmap_cli.main import cli


def invoke(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.output


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """home3, seed 0, amcl-like poses, 150 frames at 160×120, with simulated wall masks."""
    scan = tmp_path_factory.mktemp("floorplan") / "home3"
    code, out = invoke(
        "synth",
        scan,
        "--preset",
        "home3",
        "--seed",
        0,
        "--frames",
        150,
        "--width",
        160,
        "--height",
        120,
        "--poses",
        "amcl-like",
        "-q",
    )
    assert code == 0, out
    return scan


def run_and_eval(scan: Path, out: Path, *sets: str) -> dict:
    code, text = invoke("floorplan", scan, out, "-q", *[a for s in sets for a in ("--set", s)])
    assert code == 0, text
    code, text = invoke("eval", "floorplan", out, scan, "--json")
    assert code == 0, text
    return json.loads(text)


def test_floorplan_with_wall_masks_reaches_its_thresholds(home: Path, tmp_path: Path) -> None:
    report = run_and_eval(home, tmp_path / "pred")
    assert report["walls"]["f1_50"] >= 0.75
    assert report["doors"]["f1_50"] >= 0.6
    assert report["rooms"]["f1"] >= 0.6
    assert report["thickness_mae_m"] <= 0.06
    stage = tmp_path / "pred" / "floorplan"
    for name, schema in (("walls", WALLS.schema), ("openings", OPENINGS.schema), ("rooms", ROOMS.schema)):
        assert pq.read_schema(stage / f"{name}.parquet").names == schema.names
    for name in ("floorplan.ply", "floorplan.svg", "floorplan.png", "manifest.json"):
        assert (stage / name).stat().st_size > 0
    manifest = json.loads((stage / "manifest.json").read_text())
    assert manifest["counts"]["wall_mask"] is True and manifest["counts"]["walls"] > 0
    for name in ("report.json", "report.md", "overlay.png"):
        assert (tmp_path / "pred" / "eval" / "floorplan" / name).is_file()
    # the written per-item matches give the report's counts, element by element
    matches = pq.read_table(tmp_path / "pred" / "eval" / "floorplan" / "matches.parquet").to_pylist()
    for element, key in (("wall", "walls"), ("door", "doors"), ("window", "windows"), ("room", "rooms")):
        outcome = [m["outcome"] for m in matches if m["element"] == element]
        assert outcome.count("matched") + outcome.count("fp") == report[key]["n_pred"], key
        assert outcome.count("matched") + outcome.count("fn") == report[key]["n_gt"], key
    code, text = invoke("floorplan", home, tmp_path / "pred")
    assert code == 0 and "up to date" in text
    # the matching tolerances are keys: walls parallel within 0.001° are none of them
    strict = ("--set", "max_angle_deg=0.001")
    code, text = invoke("eval", "floorplan", tmp_path / "pred", home, "--json", *strict)
    assert code == 0, text
    assert json.loads(text)["walls"]["f1_50"] < report["walls"]["f1_50"]


def test_wall_uncertainty_is_calibrated_over_three_trajectories(home: Path, tmp_path: Path) -> None:
    """The NEES of the walls, pooled over seeds 0–2, lies within [0.5, 2]× its expected 2. One scan's NEES
    is dominated by its own trajectory: every wall of it shares the same localization error, and seed 0's
    yaw error averages −0.42σ over its 84 s (1.9× that mean's sampling std), so its NEES is 3.9–4.1
    whatever the method does; only an average over trajectories measures the calibration."""
    nees, walls = [], 0
    for seed in (0, 1, 2):
        scan = home if seed == 0 else tmp_path / f"home3-{seed}"
        if seed:
            code, out = invoke("synth", scan, "--preset", "home3", "--seed", seed, "--frames", 150,
                               "--width", 160, "--height", 120, "--poses", "amcl-like", "-q")  # fmt: skip
            assert code == 0, out
        report = run_and_eval(scan, tmp_path / f"pred-{seed}")
        nees.append(report["nees_mean"] * report["nees_count"])
        walls += report["nees_count"]
    assert walls >= 30
    assert 0.5 * 2.0 <= sum(nees) / walls <= 2.0 * 2.0


def test_floorplan_from_geometry_only(home: Path, tmp_path: Path) -> None:
    report = run_and_eval(home, tmp_path / "pred", "wall_mask=off")
    assert report["walls"]["f1_25"] >= 0.6
    assert report["walls"]["f1_50"] >= 0.5
    manifest = json.loads((tmp_path / "pred" / "floorplan" / "manifest.json").read_text())
    assert manifest["counts"]["wall_mask"] is False


def test_bad_input_exits_2_and_writes_nothing(home: Path, tmp_path: Path) -> None:
    code, text = invoke("floorplan", tmp_path / "missing", tmp_path / "out")
    assert code == 2 and "missing" in text and not (tmp_path / "out").exists()
    code, text = invoke("floorplan", home, tmp_path / "out", "--set", "no_such_key=1")
    assert code == 2 and "no_such_key" in text and not (tmp_path / "out").exists()
    code, text = invoke("eval", "floorplan", tmp_path / "out", home)
    assert code == 2 and "walls.parquet" in text
    code, text = invoke("eval", "floorplan", tmp_path, tmp_path)
    assert code == 2
    code, text = invoke("eval", "floorplan", tmp_path, home, "--set", "iou=0.3")
    assert code == 2 and "unknown key 'iou'" in text
