"""A stage's --set value outside its key's range: exit 2, one line giving the range, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.factories import make_scan


@pytest.mark.parametrize(
    ("stage", "item", "problem"),
    [
        ("floorplan", "min_depth_m=-1", "min_depth_m must be >= 0 (got -1)"),
        ("floorplan", "offset_bin_m=0", "offset_bin_m must be > 0 (got 0)"),
        ("floorplan", "min_observations=0", "min_observations must be >= 1 (got 0)"),
        ("floorplan", "pose_sigma=[0.02, -1]", "every value of pose_sigma must be >= 0 (got [0.02, -1])"),
        ("refine-poses", "voxel_m=0", "voxel_m must be > 0 (got 0)"),
        ("refine-poses", "loop_min_cos=2", "loop_min_cos must be in [-1, 1] (got 2)"),
        ("refine-detections", "decay=1.2", "decay must be in [0, 1] (got 1.2)"),
        ("objects", "max_skipped_share=-0.1", "max_skipped_share must be in [0, 1] (got -0.1)"),
    ],
)
def test_a_value_outside_the_range_is_refused(tmp_path: Path, stage: str, item: str, problem: str) -> None:
    scan = make_scan(tmp_path / "scan", frames=3)
    out = tmp_path / "out"
    before = snapshot(scan)
    line = assert_one_line_error(run_cli(stage, scan, out, "--set", item), "--set", problem)
    assert line == f"error: --set: {problem}"
    assert not out.exists()
    assert snapshot(scan) == before
