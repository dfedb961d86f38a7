"""validate_scan's summary numbers on factory scans, whose path, depth and files are known exactly."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipelines.io.scan_format import DETECTIONS_PARQUET, GT_DIR
from pipelines.io.validate import validate_scan
from tests.factories import make_scan

FRAMES, W, H = 8, 64, 48
STEP_M = 0.05  # the factory's camera moves 5 cm along x per frame
FPS = 30.0
# a detections.parquet row (docs/detections-format.md) without mask
ROW = {
    "frame": 0, "det": 0, "label": "chair", "label_index": 0, "score": 0.8, "probs": [0.6, 0.4],
    "box": [0, 0, 1, 1], "mask": "", "kind": "thing",
}  # fmt: skip


def test_summary_of_a_factory_scan(tiny_scan: Path) -> None:
    ticks: list[None] = []
    report = validate_scan(tiny_scan, on_frame=lambda: ticks.append(None))
    s = report.summary
    assert report.valid and report.problems == []
    assert (s["frames"], s["frames_valid"], s["width"], s["height"]) == (FRAMES, FRAMES, W, H)
    assert s["fx"] == pytest.approx(0.9 * W) and s["cx"] == pytest.approx(W / 2 - 0.5)
    assert s["trajectory_length_m"] == pytest.approx((FRAMES - 1) * STEP_M, abs=1e-12)
    assert s["duration_s"] == pytest.approx((FRAMES - 1) / FPS)
    assert s["depth_valid_fraction"] == 1.0
    assert s["depth_min_m"] == s["depth_median_m"] == s["depth_max_m"] == pytest.approx(2.0)
    assert s["pose_cov_present"] is True and s["has_depth"] is True
    assert s["source_format"] == "test" and s["labels"] == 2
    assert (s["detections_present"], s["detections"], s["gt_files"]) == (False, 0, [])
    assert len(ticks) == FRAMES
    assert report.to_json()["valid"] is True


def test_depth_fraction_and_range(tmp_path: Path) -> None:
    """Left half of every depth image invalid; the right half 1 m at the top and 3 m at the bottom."""
    scan = make_scan(tmp_path / "scan")
    depth = np.zeros((H, W), np.uint16)
    depth[: H // 2, W // 2 :] = 1000
    depth[H // 2 :, W // 2 :] = 3000
    for png in sorted((scan / "depth").glob("*.png")):
        cv2.imwrite(str(png), depth)
    s = validate_scan(scan).summary
    assert s["depth_valid_fraction"] == 0.5
    assert (s["depth_min_m"], s["depth_max_m"]) == pytest.approx((1.0, 3.0))


def test_scan_without_depth_or_covariance(tmp_path: Path) -> None:
    report = validate_scan(make_scan(tmp_path / "scan", depth=False, pose_cov=False))
    s = report.summary
    assert report.valid
    assert (s["has_depth"], s["pose_cov_present"], s["depth_valid_fraction"]) == (False, False, 0.0)
    assert s["depth_min_m"] is None and s["depth_median_m"] is None


def test_broken_frame_counts_and_trajectory(tmp_path: Path) -> None:
    """The last frame's rgb is gone: 7 valid frames, the path ends one step earlier, one problem."""
    scan = make_scan(tmp_path / "scan")
    last = scan / "rgb" / f"{FRAMES - 1:06d}.png"
    last.unlink()
    report = validate_scan(scan)
    assert report.problems == [(str(last), "missing")]
    assert report.summary["frames_valid"] == FRAMES - 1
    assert report.summary["trajectory_length_m"] == pytest.approx((FRAMES - 2) * STEP_M, abs=1e-12)
    assert report.to_json()["problems"] == [{"path": str(last), "problem": "missing"}]


def test_ground_truth_and_detections_are_listed(tiny_scan: Path) -> None:
    (tiny_scan / GT_DIR).mkdir()
    (tiny_scan / GT_DIR / "floorplan.json").write_text(json.dumps({"walls": []}))
    pq.write_table(
        pa.table({"instance": [1, 2], "label": ["chair", "table"]}), tiny_scan / GT_DIR / "objects.parquet"
    )
    rows = [
        {**ROW, "frame": f, "det": d, "probs": [0.7, 0.2, 0.1], "box": [0, 0, 9, 9]}
        for f in range(3)
        for d in range(2)
    ]
    pq.write_table(pa.Table.from_pylist(rows), tiny_scan / DETECTIONS_PARQUET)
    report = validate_scan(tiny_scan)
    assert report.valid, report.problems
    s = report.summary
    assert s["gt_files"] == ["floorplan.json", "objects.parquet"]
    assert (s["detections_present"], s["detections"]) == (True, 6)


def test_detections_for_unknown_frames(tiny_scan: Path) -> None:
    rows = [{**ROW, "frame": 99}]
    pq.write_table(pa.Table.from_pylist(rows), tiny_scan / DETECTIONS_PARQUET)
    assert validate_scan(tiny_scan).problems == [
        (str(tiny_scan / DETECTIONS_PARQUET), "frame 99 is not in frames.parquet")
    ]
