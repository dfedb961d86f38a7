"""Regression (issue 18): a flat wall imaged at one quantized depth crashed the floor plan with
`LinAlgError: Singular matrix` in the fusion (zero residual → zero covariance). It now fuses into a wall."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipelines.floorplan import floorplan_stage
from pipelines.floorplan.floorplan_config import CONFIG
from pipelines.io.scan_reader import Scan
from pipelines.io.tables.floorplan import WALLS
from tests.factories import make_scan


@pytest.mark.parametrize(("wall_m", "depth_scale"), [(2.0, 1000.0), (3.2, 5000.0)])
def test_a_wall_at_one_quantized_depth_becomes_a_wall(
    tmp_path: Path, wall_m: float, depth_scale: float
) -> None:
    """Every depth pixel of every frame stores the same uint16 value (wall_m · depth_scale): each frame's
    patch has zero residual, so only the sensor's quantization floor gives it a covariance."""
    root = make_scan(
        tmp_path / "wall", frames=4, width=160, height=120, wall_m=wall_m, depth_scale=depth_scale
    )
    config = {k: p.default for k, p in CONFIG.items()}
    result = floorplan_stage.run(floorplan_stage.Inputs(Scan.open(root)), tmp_path / "out", config)
    counts = result.counts
    assert counts["observations"] == 4 and counts["dropped_observations"] == 0
    assert counts["degenerate_patches"] == 0 and counts["walls"] == 1
    (wall,) = WALLS.read(result.out_dir).to_pylist()
    assert abs(wall["pps"][2] + wall_m) < 0.01  # the face n·x = d with d = −wall_m
    assert np.linalg.eigvalsh(np.reshape(wall["pps_cov"], (3, 3))).min() > 0.0
