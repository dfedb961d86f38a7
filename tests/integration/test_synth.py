"""`semmap synth` end to end: valid scans for every preset, everything seen, CLI errors write nothing."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.io.config import resolve_config
from pipelines.io.validate import validate_scan
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC
from semmap_cli.main import cli

LOW_RES = ["width=64", "height=48", "detector='none'", "gt_points_per_m2=20.0"]


@pytest.mark.parametrize("preset", list(PRESETS))
def test_every_preset_validates(tmp_path: Path, preset: str) -> None:
    for poses in ("exact", "amcl-like", "drifting"):
        cfg = resolve_config(SPEC, PRESETS, preset, overrides=[*LOW_RES, "frames=4", f"poses='{poses}'"])
        synth_stage.run(synth_stage.Inputs(), tmp_path / poses, cfg)
        report = validate_scan(tmp_path / poses)
        assert report.valid, report.problems
        assert report.summary["pose_cov_present"] == (poses != "exact")
    gt = tmp_path / "exact" / "gt"
    assert {"floorplan.json", "objects.parquet", "instances.ply", "places.json", "trajectory.parquet"} <= {
        p.name for p in gt.iterdir()
    }
    assert pq.read_table(gt / "trajectory.parquet").column_names == ["frame", "timestamp", "T_world_cam"]


@pytest.mark.parametrize("preset", ["home3", "home-manhattan", "home-free", "office8"])
def test_everything_is_seen(tmp_path: Path, preset: str) -> None:
    """Over the whole drive every wall, opening, object, floor and ceiling covers some pixels."""
    cfg = resolve_config(
        SPEC, PRESETS, preset, overrides=[*LOW_RES, "width=160", "height=120", "poses='exact'"]
    )
    summary = synth_stage.run(synth_stage.Inputs(), tmp_path / preset, cfg).counts
    seen = json.loads((tmp_path / preset / "gt" / "visibility.json").read_text())
    for kind in ("walls", "openings", "objects", "floors", "ceilings"):
        unseen = [k for k, v in seen[kind].items() if v == 0]
        assert not unseen, f"{kind} never seen: {unseen}"
    assert summary["sessions"][0]["unseen"] == {}


def test_cli_synth_and_bad_layout(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "scan"
    res = runner.invoke(
        cli,
        [
            "synth",
            str(out),
            "--preset",
            "tiny",
            "--detector",
            "none",
            "--frames",
            "5",
            "--quiet",
            "--set",
            "width=64",
            "--set",
            "height=48",
        ],
    )
    assert res.exit_code == 0, res.output
    assert validate_scan(out).valid
    again = runner.invoke(
        cli,
        [
            "synth",
            str(tmp_path / "replay"),
            "--layout",
            str(out / "gt" / "layout.json"),
            "--detector",
            "none",
            "--frames",
            "3",
            "--width",
            "64",
            "--height",
            "48",
            "-q",
        ],
    )
    assert again.exit_code == 0, again.output
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "semmap-layout/1", "rooms": []}')
    res = runner.invoke(cli, ["synth", str(tmp_path / "never"), "--layout", str(bad), "--detector", "none"])
    assert res.exit_code == 2 and str(bad) in res.output
    assert not (tmp_path / "never").exists()
    res = runner.invoke(cli, ["synth", str(tmp_path / "never"), "--set", "colour=1"])
    assert res.exit_code == 2 and "unknown key" in res.output
