"""`semmap localize build-map` on a scan without depth: map points triangulated between keyframes
(pipelines/localize/triangulate.py), checked against the exact depth of the synthetic scene, and
queries of a second drive localized against that map; depth-less scans that cannot be triangulated
are refused (`points = "depth"` on such a scan: tests/badinput/test_localize_badinput.py)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipelines.io.config import resolve_config
from pipelines.io.scan_reader import Scan
from pipelines.io.scan_writer import ScanWriter
from pipelines.localize.localize_config import BUILD_CONFIG
from pipelines.localize.mapdata import load_map
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.factories import make_scan
from tests.localize_cli import cli_json, query_and_evaluate

# exact depth (the truth of the points), exact poses, one look in both drives
SYNTH = ["seed=0", "frames=30", "width=320", "height=240", 'poses="exact"', 'detector="none"',
         "sessions=2", "change=0.0", "appearance_seed=0", "texture_size=4096", "distinct_faces=true",
         "depth_noise=false"]  # fmt: skip


def without_depth(src: Path, dst: Path) -> Path:
    """A copy of scan `src` with its depth column empty (colour images linked)."""
    scan = Scan.open(src)
    with ScanWriter(dst, scan.meta, link=True) as w:
        for i in range(len(scan)):
            f = scan.frame_header(i)
            w.add_frame(f.frame, f.timestamp, f.T_world_cam, rgb_src=f.rgb_path, pose_cov=f.pose_cov)
    return dst


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tri")
    synth_stage.run(
        synth_stage.Inputs(),
        root / "home",
        resolve_config(SPEC, PRESETS, "home3", overrides=SYNTH),
        force=True,
    )
    without_depth(root / "home" / "session1", root / "nodepth")
    root.joinpath("build.json").write_text(
        json.dumps(cli_json("localize", "build-map", root / "nodepth", root / "map"))
    )
    return root


def test_triangulated_points_lie_on_the_scene(home: Path) -> None:
    """Each map point against the exact depth at its keypoint (bilinear, off depth edges), and its
    reprojection in its own keyframe."""
    counts = json.loads((home / "build.json").read_text())["counts"]
    assert counts["points_source"] == "triangulate"
    m = load_map(home / "map")
    assert len(m.pt_xyz) == counts["points"] > 5000
    # a track's point is one map point per observing keyframe: every position appears ≥ 2 times
    _, per_xyz = np.unique(m.pt_xyz, axis=0, return_counts=True)
    assert per_xyz.min() >= 2
    truth = Scan.open(home / "home" / "session1")
    row = {int(f): i for i, f in enumerate(truth.frame_ids)}
    max_error = BUILD_CONFIG["triangulate_max_error_px"].default
    errors, reproj = [], []
    start = m.kf_start
    for k, frame in enumerate(m.kf_frame):
        sl = slice(start[k], start[k + 1])
        if sl.stop == sl.start:
            continue
        depth = truth.load_frame(row[int(frame)], rgb=False).depth
        T = m.kf_pose[k]
        cam = (m.pt_xyz[sl] - T[:3, 3]) @ T[:3, :3]
        pix, z = m.camera.project(cam)
        assert np.all(z > 0)
        reproj.append(np.linalg.norm(pix - m.pt_xy[sl], axis=1))
        uv = m.pt_xy[sl].astype(np.float32)
        z_true = cv2.remap(depth, uv.reshape(1, -1, 2), None, cv2.INTER_LINEAR).ravel()
        u0 = np.clip(np.floor(uv[:, 0]).astype(int), 0, depth.shape[1] - 2)
        v0 = np.clip(np.floor(uv[:, 1]).astype(int), 0, depth.shape[0] - 2)
        nb = np.stack([depth[v0, u0], depth[v0, u0 + 1], depth[v0 + 1, u0], depth[v0 + 1, u0 + 1]], axis=1)
        ok = (nb > 0).all(axis=1) & (nb.max(axis=1) - nb.min(axis=1) < 0.05 * nb.min(axis=1))
        true_cam = m.camera.backproject(uv[ok].astype(np.float64), z_true[ok].astype(np.float64))
        errors.append(np.linalg.norm(cam[ok] - true_cam, axis=1))
    e = np.concatenate(errors)
    assert len(e) > 0.8 * len(m.pt_xyz)  # most points have a truth to compare with
    assert np.concatenate(reproj).max() <= max_error + 1e-6
    # measured: median 0.76 cm, p90 3.2 cm, 1.4 % beyond 10 cm (320×240, f = 262 px)
    assert np.median(e) < 0.015
    assert np.percentile(e, 90) < 0.05
    assert np.mean(e > 0.1) < 0.03


def test_queries_localize_against_the_triangulated_map(home: Path) -> None:
    q = home / "home" / "session2"
    out = home / "q"
    report = query_and_evaluate(home / "map", q, out, "--matcher", "ratio", "--set", "frame_stride=3")
    assert report["queries"] == report["matched_to_gt"] == 10
    assert report["recall_5cm_5deg"] >= 0.7
    assert report["recall_5m_10deg"] == report["localized_rate"]  # no confident wrong pose


def test_depthless_scan_without_overlap_is_refused(tmp_path: Path) -> None:
    """Noise images (no two frames show the same texture): nothing to triangulate."""
    scan = make_scan(tmp_path / "noise", frames=3, width=320, height=240, depth=False)
    r = run_cli("localize", "build-map", scan, tmp_path / "map")
    assert_one_line_error(r, scan / "frames.parquet", "map points could be triangulated from 3 keyframes")
    assert snapshot(tmp_path / "map") == {}


def test_depthless_scan_with_one_keyframe_is_refused(home: Path, tmp_path: Path) -> None:
    r = run_cli("localize", "build-map", home / "nodepth", tmp_path / "map", "--set", "frame_stride=100")
    assert_one_line_error(r, home / "nodepth" / "frames.parquet", "only 0 map points could be triangulated")
    assert snapshot(tmp_path / "map") == {}
