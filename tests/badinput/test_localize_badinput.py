"""`semmap localize` and `semmap eval localize` on broken inputs: exit 2, one line naming the file,
nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pipelines.io.tables.localize import POSES
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.factories import make_scan


@pytest.fixture(scope="module")
def maps(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A scan (noise images: keypoints everywhere) and maps of it built with SIFT and with AKAZE."""
    root = tmp_path_factory.mktemp("locbad")
    scan = make_scan(root / "scan", frames=3, width=320, height=240)
    out = {"scan": scan}
    for det in ("sift", "akaze"):
        r = run_cli(
            "localize",
            "build-map",
            scan,
            root / f"map_{det}",
            "--detector",
            det,
            "--set",
            "colmap_export=false",
        )
        assert r.exit_code == 0, r.output
        out[det] = root / f"map_{det}"
    return out


def test_query_against_a_folder_that_is_no_map(maps: dict[str, Path], tmp_path: Path) -> None:
    r = run_cli("localize", "query", tmp_path / "nomap", maps["scan"], tmp_path / "out")
    assert_one_line_error(
        r,
        tmp_path / "nomap" / "localize_map" / "map.json",
        "missing (not a `semmap localize build-map` output)",
    )
    assert not (tmp_path / "out").exists()


def test_query_descriptor_incomparable_with_the_map(maps: dict[str, Path], tmp_path: Path) -> None:
    r = run_cli("localize", "query", maps["akaze"], maps["scan"], tmp_path / "out", "--detector", "orb")
    assert_one_line_error(
        r, maps["akaze"] / "localize_map" / "map.json", "akaze descriptor cannot be computed at orb keypoints"
    )
    assert not (tmp_path / "out").exists()


def test_unknown_map_format(maps: dict[str, Path], tmp_path: Path) -> None:
    bad = tmp_path / "map"
    (bad / "localize_map").mkdir(parents=True)
    meta = json.loads((maps["sift"] / "localize_map" / "map.json").read_text())
    (bad / "localize_map" / "map.json").write_text(json.dumps({**meta, "format": "semmap-localize-map/9"}))
    r = run_cli("localize", "query", bad, maps["scan"], tmp_path / "out")
    assert_one_line_error(r, bad / "localize_map" / "map.json", "unknown map format 'semmap-localize-map/9'")
    assert not (tmp_path / "out").exists()


def test_missing_map_table(maps: dict[str, Path], tmp_path: Path) -> None:
    import shutil

    bad = tmp_path / "map"
    shutil.copytree(maps["sift"], bad)
    (bad / "localize_map" / "points.parquet").unlink()
    r = run_cli("localize", "query", bad, maps["scan"], tmp_path / "out")
    assert_one_line_error(r, bad / "localize_map" / "points.parquet", "missing")


def test_build_map_needs_depth(tmp_path: Path) -> None:
    scan = make_scan(tmp_path / "nodepth", frames=2, width=320, height=240, depth=False)
    r = run_cli("localize", "build-map", scan, tmp_path / "map", "--set", "points=depth")
    assert_one_line_error(r, scan / "frames.parquet", "the map needs depth images")
    assert snapshot(tmp_path / "map") == {}


def test_frame_selection_that_selects_nothing(maps: dict[str, Path], tmp_path: Path) -> None:
    r = run_cli(
        "localize",
        "build-map",
        maps["scan"],
        tmp_path / "map",
        "--set",
        "frame_stride=10",
        "--set",
        "frame_offset=7",
    )
    assert_one_line_error(r, maps["scan"] / "frames.parquet", "no frame id % 10 == 7")
    assert snapshot(tmp_path / "map") == {}


def test_eval_without_query_output(maps: dict[str, Path], tmp_path: Path) -> None:
    r = run_cli("eval", "localize", tmp_path / "nothing", maps["scan"])
    assert_one_line_error(r, tmp_path / "nothing" / "localize" / "poses.parquet", "missing")
    assert not (tmp_path / "nothing").exists()


def test_eval_of_a_broken_query_output(maps: dict[str, Path], tmp_path: Path) -> None:
    """poses.parquet is read through tables.localize.POSES: its one error shape, naming the file."""
    poses = tmp_path / "pred" / "localize" / "poses.parquet"
    poses.parent.mkdir(parents=True)
    poses.write_bytes(b"not parquet")
    r = run_cli("eval", "localize", tmp_path / "pred", maps["scan"])
    assert_one_line_error(r, poses, "unreadable Parquet")
    assert not (tmp_path / "pred" / "eval").exists()


def test_eval_against_truth_without_poses(maps: dict[str, Path], tmp_path: Path) -> None:
    """The true poses are read through tables.scan.FRAMES: a missing column names the file."""
    gt = make_scan(tmp_path / "gt", frames=2)
    frames = pq.read_table(gt / "frames.parquet")
    pq.write_table(frames.drop_columns(["T_world_cam"]), gt / "frames.parquet")
    pred = tmp_path / "pred" / "localize"
    pred.mkdir(parents=True)
    POSES.write([], pred)
    r = run_cli("eval", "localize", tmp_path / "pred", gt)
    assert_one_line_error(r, gt / "frames.parquet", "missing columns: T_world_cam")
