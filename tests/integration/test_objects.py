"""`semmap objects` end to end on two sessions of a small synthetic home: LTC-Mapping against the naive
baseline, the second session's update of the first map, artifacts and the skip rule.

The map is scored here against gt/objects.parquet by 3D IoU with pipelines.core.boxes3d (greedy, by
score), an independent check of the artifact; `semmap eval objects` is the full protocol.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.core.boxes3d import iou_matrix
from pipelines.io.detections import read_detections
from pipelines.io.tables.objects import OBJECTS
from semmap_cli.main import cli


def invoke(*args) -> dict:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return json.loads(result.output) if "--json" in args else {}


@pytest.fixture(scope="module")
def visits(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two visits of the `tiny` home (160×120, amcl-like poses, realistic detector), 30 % changed."""
    root = tmp_path_factory.mktemp("objects") / "visits"
    invoke("synth", root, "--preset", "tiny", "--seed", 4, "--sessions", 2, "--change", 0.3, "-q")
    return root


@pytest.fixture(scope="module")
def maps(visits: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("maps")
    runs = {}
    for preset in ("ltc", "naive"):
        first, second = out / f"{preset}1", out / f"{preset}2"
        runs[preset + "1"] = invoke("objects", visits / "session1", first, "--preset", preset, "--json")
        runs[preset + "2"] = invoke(
            "objects", visits / "session2", second, "--preset", preset, "--map", first, "--json"
        )
    (out / "runs.json").write_text(json.dumps(runs))
    return {k: out / k for k in ("ltc1", "ltc2", "naive1", "naive2")} | {"runs": out / "runs.json"}


def boxes(rows: list[dict]) -> list[tuple]:
    return [(np.array(r["centre"]), np.array(r["size"]), r["yaw"]) for r in rows]


def active(out: Path) -> list[dict]:
    rows = pq.read_table(out / "objects" / "objects.parquet").to_pylist()
    return sorted((r for r in rows if r["status"] == "active"), key=lambda r: -r["score"])


def score(out: Path, scan: Path, iou_min: float = 0.25) -> tuple[float, float]:
    """(F1, duplicate share): greedy class-agnostic matching of the active objects by score; a
    duplicate is an object whose best ground-truth box was already taken."""
    pred = active(out)
    gt = pq.read_table(scan / "gt" / "objects.parquet").to_pylist()
    M = iou_matrix(boxes(pred), boxes(gt))
    taken = np.zeros(len(gt), bool)
    tp = dup = 0
    for i in range(len(pred)):
        j = int(np.argmax(M[i]))
        if M[i, j] < iou_min:
            continue
        if taken[j]:
            dup += 1
        else:
            taken[j], tp = True, tp + 1
    return 2 * tp / (len(pred) + len(gt)), dup / max(tp + dup, 1)


def test_ltc_beats_the_naive_baseline(visits: Path, maps: dict[str, Path]) -> None:
    f1_ltc, dup_ltc = score(maps["ltc1"], visits / "session1")
    f1_naive, dup_naive = score(maps["naive1"], visits / "session1")
    assert f1_ltc >= 0.45
    assert f1_ltc >= f1_naive + 0.2
    assert dup_ltc <= 0.1 and dup_naive >= dup_ltc
    assert len(active(maps["naive1"])) >= 1.5 * len(active(maps["ltc1"]))  # the baseline fragments


def test_the_second_session_forgets_what_moved(visits: Path, maps: dict[str, Path]) -> None:
    changes = json.loads((visits / "session2" / "gt" / "changes.json").read_text())
    changed = {c["instance"] for c in changes}
    gone = {c["instance"] for c in changes if c["change"] in ("moved", "removed")}
    gt1 = pq.read_table(visits / "session1" / "gt" / "objects.parquet").to_pylist()

    def still_there(preset: str) -> dict[int, bool]:
        """For each session-1 object the first map holds (IoU ≥ 0.25), whether the second map still
        holds an active object on its session-1 box."""
        first, second = active(maps[preset + "1"]), active(maps[preset + "2"])
        M1, M2 = iou_matrix(boxes(first), boxes(gt1)), iou_matrix(boxes(second), boxes(gt1))
        return {
            g["instance"]: bool(M2[:, j].max(initial=0) >= 0.25)
            for j, g in enumerate(gt1)
            if M1[:, j].max(initial=0) >= 0.25
        }

    ltc, naive = still_there("ltc"), still_there("naive")
    assert any(not ltc[i] for i in gone if i in ltc)  # a moved or removed object left the map
    kept = [i for i in ltc if i not in changed]
    assert len(kept) >= 4 and sum(not ltc[i] for i in kept) <= 1  # what stayed, stayed (one slip allowed)
    assert all(naive[i] for i in gone if i in naive) and any(i in naive for i in gone)  # the static map
    runs = json.loads(maps["runs"].read_text())
    assert runs["ltc2"]["counts"]["session"] == 2 and runs["ltc2"]["counts"]["previous_objects"] > 0
    assert runs["naive2"]["counts"]["removed_objects"] == 0


def test_artifacts_and_links(visits: Path, maps: dict[str, Path]) -> None:
    out = maps["ltc1"] / "objects"
    for name in ("objects.parquet", "associations.parquet", "objects.ply", "objects.glb", "objects.png"):
        assert (out / name).stat().st_size > 0, name
    table = pq.read_table(out / "objects.parquet")
    assert table.schema.equals(OBJECTS.schema)
    rows = table.to_pylist()
    assert all(r["observations"] >= 2 and r["views"] >= r["observations"] for r in rows)
    links = pq.read_table(out / "associations.parquet").to_pylist()
    dets = read_detections(visits / "session1" / "detections.parquet")
    known = set(zip(dets.frame.tolist(), dets.det.tolist(), strict=True))
    assert links and all((r["frame"], r["det"]) in known for r in links)
    assert {r["instance"] for r in links} == {r["instance"] for r in rows}  # every object has its detections
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["association"] == "corners" and manifest["counts"]["fps_compute"] > 0
    # unchanged inputs and configuration: skipped; --force redoes it
    assert invoke("objects", visits / "session1", maps["ltc1"], "--json")["skipped"] is True
    assert invoke("objects", visits / "session1", maps["ltc1"], "--force", "--json")["skipped"] is False
