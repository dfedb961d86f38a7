"""`semmap synth --preset home-large` end to end: a small render of a large home gives a valid scan whose
ground truth is the generated plan (rooms with their floor step, walls with the rooms they separate)."""

from __future__ import annotations

import json
from pathlib import Path

from pipelines.io.config import resolve_config
from pipelines.io.tables import scan as scan_files
from pipelines.io.validate import validate_scan
from pipelines.synth import synth_stage
from pipelines.synth.home_large import generate_home
from pipelines.synth.synth_config import PRESETS, SPEC


def test_home_large_renders_end_to_end(tmp_path: Path) -> None:
    cfg = resolve_config(SPEC, PRESETS, "home-large", overrides=["width=160", "height=120", "frames=30"])
    synth_stage.run(synth_stage.Inputs(), tmp_path / "scan", cfg)
    assert scan_files.FRAMES.read(tmp_path / "scan").num_rows == 30
    report = validate_scan(tmp_path / "scan")  # every frame sees something: no viewpoint in a closet
    assert report.valid, report.problems
    gt = json.loads((tmp_path / "scan" / "gt" / "layout.json").read_text())
    layout = generate_home(cfg, 0).to_json()  # the generator is deterministic in the seed
    assert {k: gt[k] for k in ("rooms", "walls", "objects")} == {
        k: layout[k] for k in ("rooms", "walls", "objects")
    }
    assert next(r["floor_z"] for r in gt["rooms"] if r["category"] == "garage") < -0.09
    assert all(1 <= len(w["rooms"]) <= 2 for w in gt["walls"]) and gt["objects"]
