"""Localization on the 7-Scenes red kitchen (first 400 frames): a 10-keyframe SIFT map (frames 0, 40,
…), queries halfway between keyframes (20, 60, …); and queries from elsewhere (a TUM office frame, a
blank image) that must come back not localized."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.io.images import read_rgb
from pipelines.io.scan_format import ScanMeta
from pipelines.io.scan_reader import Scan
from pipelines.io.scan_writer import ScanWriter
from semmap_cli.main import cli

pytestmark = pytest.mark.real_data
QUERIES = ["--set", "frame_stride=40", "--set", "frame_offset=20"]


def _cli(*args: str | Path) -> dict:
    r = CliRunner().invoke(cli, [str(a) for a in args] + ["--json", "-q"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def kitchen(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    src = shared_data / "7scenes_redkitchen_1000"
    if not src.is_dir():
        pytest.skip(f"{src} not found")
    root = tmp_path_factory.mktemp("kitchen_loc")
    r = CliRunner().invoke(cli, ["import", "7scenes", str(src), str(root / "scan"), "--stride", "20",
                                 "--max-frames", "20", "--link", "-q"])  # fmt: skip
    assert r.exit_code == 0, r.output
    _cli(
        "localize",
        "build-map",
        root / "scan",
        root / "map",
        "--set",
        "frame_stride=40",
        "--set",
        "colmap_export=false",
    )
    return root


@pytest.mark.parametrize(
    ("detector", "matcher"), [("sift", "ratio"), ("akaze", "coplamatch"), ("brisk", "coplamatch")]
)
def test_queries_between_keyframes(kitchen: Path, detector: str, matcher: str) -> None:
    out = kitchen / f"q_{detector}_{matcher}"
    _cli(
        "localize",
        "query",
        kitchen / "map",
        kitchen / "scan",
        out,
        "--detector",
        detector,
        "--matcher",
        matcher,
        *QUERIES,
    )
    report = _cli("eval", "localize", out, kitchen / "scan")
    assert report["queries"] == report["matched_to_gt"] == 10
    assert report["recall_10cm_10deg"] >= 0.8  # measured: 1.0 for each
    assert report["localized_median_t_m"] < 0.05


def test_literal_orb_is_never_confidently_wrong(kitchen: Path) -> None:
    """Literal ORB keypoints with SIFT descriptors carry almost no descriptor signal: whatever
    CoplaMatch localizes must be right."""
    out = kitchen / "q_orb"
    _cli("localize", "query", kitchen / "map", kitchen / "scan", out, "--detector", "orb", *QUERIES)
    report = _cli("eval", "localize", out, kitchen / "scan")
    assert report["recall_50cm_5deg"] == report["localized_rate"]


def test_frames_from_elsewhere_are_not_localized(kitchen: Path, shared_data: Path) -> None:
    tum = sorted((shared_data / "tum_fr3_long_office_rgb17").glob("*.png"))[:3]
    if not tum:
        pytest.skip("tum_fr3_long_office_rgb17 not found")
    camera = Scan.open(kitchen / "scan").camera
    meta = ScanMeta(name="elsewhere", camera=camera, source={"format": "test"}, labels=[])
    with ScanWriter(kitchen / "elsewhere", meta, rgb_ext=".png") as w:
        w.add_frame(0, 0.0, np.eye(4), rgb=np.zeros((camera.height, camera.width, 3), np.uint8))
        for i, p in enumerate(tum, 1):
            w.add_frame(i, float(i), np.eye(4), rgb=read_rgb(p, (camera.width, camera.height)))
    for matcher in ("ratio", "coplamatch"):
        out = kitchen / f"q_elsewhere_{matcher}"
        _cli("localize", "query", kitchen / "map", kitchen / "elsewhere", out, "--matcher", matcher)
        rows = pq.read_table(out / "localize" / "poses.parquet").to_pylist()
        assert len(rows) == 4
        assert not any(r["localized"] for r in rows), [r["reason"] for r in rows]
        assert all(r["reason"] for r in rows)


def test_triangulated_map_localizes(kitchen: Path) -> None:
    """The same keyframes without their depth: map points triangulated through pycolmap."""
    out = kitchen / "map_tri"
    built = _cli("localize", "build-map", kitchen / "scan", out, "--set", "frame_stride=40", "--set",
                 "colmap_export=false", "--set", 'points="triangulate"')  # fmt: skip
    assert built["counts"]["points_source"] == "triangulate"
    assert built["counts"]["points"] > 1000
    q = kitchen / "q_tri"
    _cli("localize", "query", out, kitchen / "scan", q, "--matcher", "ratio", *QUERIES)
    report = _cli("eval", "localize", q, kitchen / "scan")
    assert report["recall_10cm_10deg"] >= 0.8
