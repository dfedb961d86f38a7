"""`world_offset_m` / `world_yaw_deg`: the same images, and every pose, covariance and gt/ file moved by G."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import open3d as o3d
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.floorplan import CONFIG, load_ground_truth, score
from pipelines.io.config import resolve_config
from pipelines.io.validate import validate_scan
from pipelines.synth import synth_stage
from pipelines.synth.layout import Layout
from pipelines.synth.synth_config import PRESETS, SPEC
from pipelines.synth.world_frame import WorldFrame
from semmap_cli.main import cli

OFFSET, YAW_DEG = (25.0, -18.0), 37.0
BASE = ["detector='none'", "gt_points_per_m2=20.0", "frames=12", "poses='amcl-like'", "sessions=2"]


@pytest.fixture(scope="module")
def scans(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The tiny preset's two sessions in the layout's frame and in a world frame (25, −18) m, 37°."""
    root = tmp_path_factory.mktemp("world")
    moved = [f"world_offset_m={list(OFFSET)}", f"world_yaw_deg={YAW_DEG}"]
    for name, extra in (("plain", []), ("moved", moved)):
        cfg = resolve_config(SPEC, PRESETS, "tiny", overrides=[*BASE, *extra])
        synth_stage.run(synth_stage.Inputs(), root / name, cfg)
    return root / "plain", root / "moved"


def _inverse() -> WorldFrame:
    """G⁻¹ as a WorldFrame: turn by −yaw, offset −R(−yaw)·o."""
    yaw = -math.radians(YAW_DEG)
    c, s = math.cos(yaw), math.sin(yaw)
    return WorldFrame((-(c * OFFSET[0] - s * OFFSET[1]), -(s * OFFSET[0] + c * OFFSET[1])), yaw)


def _column(path: Path, name: str, shape: tuple[int, ...]) -> np.ndarray:
    return np.array(pq.read_table(path).column(name).to_pylist(), float).reshape(-1, *shape)


def _same_numbers(a: object, b: object) -> None:
    """Two JSON documents equal up to floating-point rounding."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same_numbers(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same_numbers(x, y)
    elif isinstance(a, float):
        assert a == pytest.approx(b, abs=1e-9)
    else:
        assert a == b


@pytest.mark.parametrize("session", ["session1", "session2"])
def test_images_equal_and_poses_moved(scans: tuple[Path, Path], session: str) -> None:
    plain, moved = (s / session for s in scans)
    assert validate_scan(moved).valid
    G = WorldFrame(OFFSET, math.radians(YAW_DEG))
    frames = pq.read_table(plain / "frames.parquet").to_pylist()
    for row in frames:
        for key in ("rgb", "depth"):
            assert (plain / row[key]).read_bytes() == (moved / row[key]).read_bytes()
    for table in ("frames.parquet", "gt/trajectory.parquet"):
        T0, T1 = (_column(s / table, "T_world_cam", (4, 4)) for s in (plain, moved))
        assert np.allclose(T1, G.matrix @ T0, atol=1e-9)
    C0, C1 = (_column(s / "frames.parquet", "pose_cov", (6, 6)) for s in (plain, moved))
    B = np.kron(np.eye(2), G.matrix[:3, :3])
    assert np.allclose(C1, B @ C0 @ B.T, rtol=1e-9, atol=1e-15)
    assert not np.allclose(C1, C0, atol=1e-6)  # the rotation does turn the planar blocks


@pytest.mark.parametrize("session", ["session1", "session2"])
def test_ground_truth_moved(scans: tuple[Path, Path], session: str, tmp_path: Path) -> None:
    plain, moved = (s / session for s in scans)
    G, back = WorldFrame(OFFSET, math.radians(YAW_DEG)), _inverse()
    layout = json.loads((plain / "gt" / "layout.json").read_text())
    _same_numbers(layout, back.layout(Layout.load(moved / "gt" / "layout.json")).to_json())
    # the floor plan truth: the moved one brought back scores perfectly against the plain one
    back.layout(Layout.load(moved / "gt" / "floorplan.json")).save(tmp_path / "gt.json", objects=False)
    (tmp_path / "gt").mkdir()
    (tmp_path / "gt.json").rename(tmp_path / "gt" / "floorplan.json")
    report, _ = score(
        load_ground_truth(plain), load_ground_truth(tmp_path), {k: p.default for k, p in CONFIG.items()}
    )
    for element in ("walls", "doors", "windows"):
        assert report[element]["f1_50"] in (1.0, None)
    assert report["rooms"]["f1"] == 1.0 and report["offset_error_m"] == pytest.approx(0.0, abs=1e-9)
    places = [json.loads((s / "gt" / "places.json").read_text())["places"] for s in (plain, moved)]
    for p0, p1 in zip(*places, strict=True):
        assert np.allclose(
            G.points(np.column_stack([p0["polygon"], np.zeros(len(p0["polygon"]))]))[:, :2], p1["polygon"]
        )
    c0, c1 = (_column(s / "gt" / "objects.parquet", "centre", (3,)) for s in (plain, moved))
    assert np.allclose(c1, G.points(c0))
    y0, y1 = (_column(s / "gt" / "objects.parquet", "yaw", ()) for s in (plain, moved))
    assert np.allclose(y1, y0 + G.yaw)
    p0, p1 = (
        o3d.t.io.read_point_cloud(str(s / "gt" / "instances.ply")).point.positions.numpy()
        for s in (plain, moved)
    )
    assert np.allclose(p1, G.points(p0), atol=1e-4)


def test_changes_moved(scans: tuple[Path, Path]) -> None:
    G = WorldFrame(OFFSET, math.radians(YAW_DEG))
    changes = [json.loads((s / "session2" / "gt" / "changes.json").read_text()) for s in scans]
    assert changes[0] and len(changes[0]) == len(changes[1])
    for a, b in zip(*changes, strict=True):
        assert a.get("old_place_seen_px") == b.get("old_place_seen_px")  # seen in the layout frame
        for key in ("old_centre", "new_centre"):
            if a[key] is not None:
                assert np.allclose(b[key], G.points(np.asarray([a[key]]))[0])
        if a["old_yaw"] is not None:
            assert b["old_yaw"] == pytest.approx(a["old_yaw"] + G.yaw)


def test_bad_world_offset_is_one_line_and_writes_nothing(tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["synth", str(tmp_path / "never"), "--set", "world_offset_m=[1.0]"])
    assert res.exit_code == 2 and "world_offset_m" in res.output and len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()
