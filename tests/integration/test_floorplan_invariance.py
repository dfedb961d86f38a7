"""The floor plan does not depend on where the world origin is: the same scan in a world moved by
(25, −18) m and turned 37° (synth's `world_offset_m` / `world_yaw_deg`: the same images, every pose,
covariance and gt/ file moved) gives every metric within 0.02 of the untransformed run (issue 18)."""

from __future__ import annotations

from pathlib import Path

import pytest

from eval.floorplan import HEADLINE_KEYS, evaluate
from eval.report import flatten
from pipelines.floorplan import CONFIG, Inputs, run
from pipelines.floorplan import PRESETS as FP_PRESETS
from pipelines.io.config import resolve_config
from pipelines.io.scan_reader import Scan
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC

MOVED = ["world_offset_m=[25.0, -18.0]", "world_yaw_deg=37.0"]
BASE = ["seed=1", "frames=150", "width=160", "height=120", "poses='amcl-like'", "gt_points_per_m2=20.0"]


def _metrics(root: Path, name: str, extra: list[str]) -> dict:
    scan = root / name
    cfg = resolve_config(SPEC, PRESETS, "home-free", overrides=[*BASE, *extra])
    synth_stage.run(synth_stage.Inputs(), scan, cfg)
    out = root / f"out-{name}"
    result = run(Inputs(Scan.open(scan)), out, resolve_config(CONFIG, FP_PRESETS), force=True)
    metrics = dict(flatten(evaluate(out, scan).metrics))
    return {"dropped": result.counts["dropped_observations"], **{k: metrics[k] for k in HEADLINE_KEYS}}


def test_moving_and_turning_the_world_changes_no_metric(tmp_path: Path) -> None:
    plain, moved = _metrics(tmp_path, "plain", []), _metrics(tmp_path, "moved", MOVED)
    assert plain["walls.f1_50"] >= 0.7  # a real floor plan, not two empty ones
    assert moved["dropped"] == plain["dropped"] == 0
    for key in HEADLINE_KEYS:
        if plain[key] is None or moved[key] is None:
            assert plain[key] is moved[key] is None, key
        else:
            assert moved[key] == pytest.approx(plain[key], abs=0.02), key
