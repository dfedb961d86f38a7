"""`semmap localize build-map / query` and `semmap eval localize` end to end on a synthetic home: the
map from one drive, queries from a second drive through the same rooms (same look, exact poses), and
queries that cannot be localized (a blank image, a frame of another home)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pycolmap
import pytest

from pipelines.io.config import resolve_config
from pipelines.io.scan_format import ScanMeta
from pipelines.io.scan_reader import Scan
from pipelines.io.scan_writer import ScanWriter
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC
from tests.localize_cli import cli_json, query_and_evaluate

LOOK = ["appearance_seed=0", "texture_size=4096", "distinct_faces=true"]


def _synth(out: Path, seed: int, frames: int, sessions: int) -> None:
    sets = [f"seed={seed}", f"frames={frames}", "width=320", "height=240", 'poses="exact"', 'detector="none"',
            f"sessions={sessions}", "change=0.0", *LOOK]  # fmt: skip
    synth_stage.run(
        synth_stage.Inputs(), out, resolve_config(SPEC, PRESETS, "home3", overrides=sets), force=True
    )


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("loc")
    _synth(root / "home", 0, 30, 2)
    _synth(root / "other", 7, 4, 1)
    cli_json("localize", "build-map", root / "home" / "session1", root / "map")
    return root


def test_second_drive_localizes(home: Path) -> None:
    q = home / "home" / "session2"
    out = home / "q_sift"
    report = query_and_evaluate(home / "map", q, out, "--matcher", "coplamatch", "--set", "frame_stride=3")
    assert report["queries"] == report["matched_to_gt"] == 10
    assert report["recall_5cm_5deg"] >= 0.7
    assert report["localized_median_t_m"] < 0.01
    # every localized query is right: no confident wrong pose
    assert report["recall_5m_10deg"] == report["localized_rate"]
    for key in ("median_t_m", "median_r_deg", "recall_1cm_1deg", "recall_10cm_10deg", "time_median_s"):
        assert key in report
    assert (out / "eval" / "localize" / "cumulative_errors.png").is_file()


def test_cross_detector_queries(home: Path) -> None:
    q = home / "home" / "session2"
    results = {}
    for matcher in ("ratio", "coplamatch"):
        out = home / f"q_akaze_{matcher}"
        results[matcher] = query_and_evaluate(
            home / "map", q, out, "--detector", "akaze", "--matcher", matcher, "--set", "frame_stride=3"
        )
    assert results["coplamatch"]["recall_5cm_5deg"] >= 0.5
    assert results["coplamatch"]["recall_5cm_5deg"] >= results["ratio"]["recall_5cm_5deg"] - 0.1
    table = pq.read_table(home / "q_akaze_coplamatch" / "localize" / "poses.parquet")
    assert max(table.column("planes").to_pylist()) > 0  # plane hypotheses were formed


def test_unlocalizable_queries_say_why(home: Path) -> None:
    """A blank image and a frame of another home come back not localized, with a reason."""
    session2, other = Scan.open(home / "home" / "session2"), Scan.open(home / "other")
    queries = home / "unlocalizable"
    meta = ScanMeta(name="unlocalizable", camera=session2.camera, source={"format": "test"}, labels=[])
    with ScanWriter(queries, meta, rgb_ext=".png") as w:
        blank = np.full((240, 320, 3), 128, np.uint8)
        w.add_frame(0, 0.0, np.eye(4), rgb=blank, depth_m=np.full((240, 320), 2.0, np.float32))
        for k in range(len(other)):
            f = other.load_frame(k)
            w.add_frame(k + 1, k + 1.0, f.T_world_cam, rgb=f.rgb, depth_m=f.depth)
    for matcher in ("ratio", "coplamatch"):
        out = home / f"q_bad_{matcher}"
        cli_json("localize", "query", home / "map", queries, out, "--matcher", matcher)
        rows = pq.read_table(out / "localize" / "poses.parquet").to_pylist()
        assert len(rows) == 1 + len(other)
        assert not any(r["localized"] for r in rows), [r["reason"] for r in rows]
        assert rows[0]["reason"].startswith("too few keypoints")
        assert all(r["reason"] and r["T_world_cam"] is None for r in rows)


def test_map_tables_and_colmap_export(home: Path) -> None:
    d = home / "map" / "localize_map"
    meta = json.loads((d / "map.json").read_text())
    assert meta["detector"] == meta["descriptor"] == "sift" and meta["image_size"] == [320, 240]
    points = pq.read_table(d / "points.parquet")
    assert points.num_rows == meta["points"] > 1000
    on_plane = np.asarray(points.column("plane").to_pylist()) >= 0
    assert on_plane.mean() > 0.5  # a home is mostly walls, floor and furniture faces
    rec = pycolmap.Reconstruction(str(d / "colmap"))
    assert rec.num_points3D() == points.num_rows and rec.num_images() == meta["keyframes"]
    # the export's poses reproject its points onto their keypoints
    image = rec.image(1)
    xy = np.array([p.xy for p in image.points2D[:20]])
    proj = np.array([image.project_point(rec.point3D(p.point3D_id).xyz) for p in image.points2D[:20]])
    np.testing.assert_allclose(proj, xy, atol=1e-3)


def test_query_detector_keyframe_vectors_find_the_keyframes(home: Path) -> None:
    # retrieval against keyframe vectors made from the query detector's own keypoints, against the map's
    # SIFT-keypoint vectors only (query_vlads=false): ORB corners and BRISK keypoints give other words
    meta = json.loads((home / "map" / "localize_map" / "map.json").read_text())
    assert meta["retrieval_detectors"] == ["akaze", "brisk", "orb"]
    cli_json(
        "localize", "build-map", home / "home" / "session1", home / "map_own", "--set", "query_vlads=false"
    )
    q = home / "home" / "session2"
    localized = {}
    for name in ("map", "map_own"):
        for det in ("orb", "brisk"):
            out = home / f"q_{name}_{det}"
            report = query_and_evaluate(home / name, q, out, "--detector", det, "--matcher", "ratio")
            localized[name, det] = report["recall_5cm_5deg"] * 30
    gained = sum(localized["map", d] - localized["map_own", d] for d in ("orb", "brisk"))
    assert gained >= 8, localized  # measured: 14 + 18 against 8 + 9 of 30 queries each
