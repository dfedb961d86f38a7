"""`semmap eval objects` end to end on a two-session synthetic scene, with maps made from its truth.

The true map must score 1, a map with duplicated objects exactly the duplicated share, shifted boxes
their known IoU, relabelled ones the relabelled share; on session 2 a map that forgot what changed
handles every change and a map that kept everything none. No mapping method is involved.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.objects import HEADLINE_KEYS, evaluate
from pipelines.io.config import resolve_config
from pipelines.io.tables.objects import OBJECTS
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC
from semmap_cli.main import cli

STABLE_KEYS = {"box", "duplicate_rate", "class_accuracy", "point", "longterm", "per_class", "counts"}
# integer bookkeeping columns the evaluation does not read (observations, views, frames seen, …)
COUNTERS = {f.name: 1 for f in OBJECTS.schema if pa.types.is_integer(f.type)}


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two sessions of one home (objects moved, removed and added in between), truth only."""
    root = tmp_path_factory.mktemp("eval_obj") / "home"
    sets = ["width=160", "height=120", "frames=40", "detector='none'", "gt_points_per_m2=40.0"]
    synth_stage.run(
        synth_stage.Inputs(),
        root,
        resolve_config(SPEC, PRESETS, "home3", overrides=[*sets, "sessions=2", "change=0.25"]),
    )
    return root


def _truth_rows(scan: Path) -> list[dict]:
    """One active map row per truth object, with its exact box; `other` for classes outside the set."""
    labels = json.loads((scan / "scan.json").read_text())["labels"]
    gt = pq.read_table(scan / "gt" / "objects.parquet").to_pylist()
    k = len(labels)
    rows = []
    for o in gt:
        label = o["label"] if o["in_label_set"] and o["label"] in labels else "other"
        index = labels.index(label) if label in labels else k
        probs = np.zeros(k + 1, np.float32)
        probs[index] = 1.0
        rows.append(
            COUNTERS
            | {
                "instance": o["instance"],
                "label": label,
                "label_index": index,
                "probs": probs.tolist(),
                "entropy": 0.0,
                "score": 0.9,
                "centre": list(o["centre"]),
                "size": list(o["size"]),
                "yaw": o["yaw"],
                "corners_observed": [True] * 8,
                "session": o["session"],
                "status": "active",
            }
        )
    return rows


def _write(out: Path, rows: list[dict]) -> Path:
    """OUT/objects/objects.parquet of these rows."""
    (out / "objects").mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=OBJECTS.schema), out / "objects" / OBJECTS.name)
    return out


def _counted(report: dict) -> int:
    return report["counts"]["gt"]


def _shift(row: dict, fraction: float) -> dict:
    """The row with its box moved along its own x by `fraction` of its length (IoU (1−f)/(1+f))."""
    c, s = np.cos(row["yaw"]), np.sin(row["yaw"])
    d = fraction * row["size"][0]
    return {**row, "centre": [row["centre"][0] + c * d, row["centre"][1] + s * d, row["centre"][2]]}


def test_true_map_scores_one(scene: Path, tmp_path: Path) -> None:
    scan = scene / "session1"
    rep = evaluate(_write(tmp_path / "true", _truth_rows(scan)), scan).metrics
    assert _counted(rep) >= 10 and rep["counts"]["gt_out_of_set"] > 0
    for key in ("ap_25", "ap_50", "f1_25", "f1_50", "precision_50", "recall_50"):
        assert rep["box"][key] == pytest.approx(1.0), key
    assert rep["box"]["iou_mean_50"] == pytest.approx(1.0)
    assert rep["duplicate_rate"] == 0.0 and rep["fragment_rate"] == 0.0 and rep["class_accuracy"] == 1.0
    assert rep["point"]["ap_25"] == 1.0 and rep["point"]["ap_50"] == 1.0
    # a box also holds the floor or table-top samples it touches: the box map's ceiling at high IoU
    assert 0.6 < rep["point"]["ap"] < 1.0
    assert rep["longterm"] is None


def test_duplicates_give_exactly_the_duplicated_share(scene: Path, tmp_path: Path) -> None:
    scan = scene / "session1"
    rows = _truth_rows(scan)
    base = evaluate(_write(tmp_path / "true", rows), scan).metrics
    named = [r for r in rows if r["label"] != "other"]
    dups = [{**_shift(r, 0.1), "instance": 1000 + i, "score": 0.5} for i, r in enumerate(named[::3])]
    rep = evaluate(_write(tmp_path / "dup", rows + dups), scan).metrics
    assert rep["counts"]["duplicates"] == len(dups) and rep["counts"]["fragments"] == 0
    assert rep["duplicate_rate"] == pytest.approx(len(dups) / (len(rows) + len(dups)))
    # every duplicate scores below every true box: AP stays 1, precision drops by the duplicates
    n = _counted(base)
    counted_dups = rep["box"]["fp_50"]
    assert rep["box"]["ap_50"] == pytest.approx(1.0)
    assert counted_dups >= len(dups) - base["counts"]["gt_ignored"] and counted_dups <= len(dups)
    assert rep["box"]["precision_50"] == pytest.approx(n / (n + counted_dups))


@pytest.mark.parametrize(("fraction", "ap_50"), [(0.2, 1.0), (0.5, 0.0)])
def test_shifted_boxes_have_their_known_iou(
    scene: Path, tmp_path: Path, fraction: float, ap_50: float
) -> None:
    scan = scene / "session1"
    rows = [_shift(r, fraction) for r in _truth_rows(scan)]
    rep = evaluate(_write(tmp_path / "shift", rows), scan).metrics
    iou = (1 - fraction) / (1 + fraction)
    assert rep["box"]["iou_mean_25"] == pytest.approx(iou, abs=0.02)
    assert rep["box"]["ap_25"] == 1.0
    assert rep["box"]["ap_50"] == ap_50
    assert rep["duplicate_rate"] == 0.0


def test_relabelled_objects_lower_class_accuracy_by_their_share(scene: Path, tmp_path: Path) -> None:
    scan = scene / "session1"
    rows = _truth_rows(scan)
    base = evaluate(_write(tmp_path / "true", rows), scan).metrics
    labels = json.loads((scan / "scan.json").read_text())["labels"]
    counted = [r for r in rows if r["label"] != "other" and base["per_class"][r["label"]]["gt"] > 0]
    wrong = {r["instance"] for r in counted[::4]}
    swap = [
        {**r, "label": labels[(labels.index(r["label"]) + 1) % len(labels)]} if r["instance"] in wrong else r
        for r in rows
    ]
    rep = evaluate(_write(tmp_path / "relabel", swap), scan).metrics
    # objects of an ignored class can be relabelled too: count only the counted ones that changed
    assert rep["class_accuracy"] < 1.0
    assert rep["class_accuracy"] >= 1.0 - len(wrong) / _counted(base) - 1e-9
    assert rep["box"]["ap_50"] < 1.0 and rep["box"]["ap_25"] < 1.0
    assert rep["duplicate_rate"] == 0.0


def test_score_min_drops_low_rows(scene: Path, tmp_path: Path) -> None:
    scan = scene / "session1"
    rows = [{**r, "score": 0.1 if i % 2 else 0.9} for i, r in enumerate(_truth_rows(scan))]
    out = _write(tmp_path / "low", rows)
    assert evaluate(out, scan).metrics["box"]["recall_50"] == 1.0
    rep = evaluate(out, scan, {"score_min": 0.5}).metrics
    assert rep["counts"]["map"] == (len(rows) + 1) // 2
    assert rep["box"]["recall_50"] < 0.8 and rep["box"]["precision_50"] == 1.0


# --- long term -----------------------------------------------------------------------------------------


def _changes(scene: Path) -> list[dict]:
    return json.loads((scene / "session2" / "gt" / "changes.json").read_text())


def test_map_that_forgot_the_changes_handles_all(scene: Path, tmp_path: Path) -> None:
    s1, s2 = _truth_rows(scene / "session1"), _truth_rows(scene / "session2")
    gone = {c["instance"] for c in _changes(scene) if c["change"] in ("moved", "removed")}
    old = [{**r, "instance": 5000 + r["instance"], "status": "removed"} for r in s1 if r["instance"] in gone]
    rep = evaluate(_write(tmp_path / "forgot", s2 + old), scene / "session2").metrics
    lt = rep["longterm"]
    assert lt["moved"] >= 1 and lt["removed"] >= 1
    assert lt["changed_handled"] == 1.0 and lt["false_removals"] == 0.0 and lt["stale"] == 0
    assert lt["added_mapped"] in (None, 1.0)
    assert rep["box"]["ap_50"] == pytest.approx(1.0)  # removed rows are not the map


def test_map_that_kept_everything_handles_none(scene: Path, tmp_path: Path) -> None:
    """The naive map: session-1 boxes never leave; moved and added objects are mapped anew."""
    s1, s2 = _truth_rows(scene / "session1"), _truth_rows(scene / "session2")
    changed = {c["instance"] for c in _changes(scene) if c["change"] in ("moved", "added")}
    new = [{**r, "instance": 5000 + r["instance"]} for r in s2 if r["instance"] in changed]
    rep = evaluate(_write(tmp_path / "kept", s1 + new), scene / "session2").metrics
    lt = rep["longterm"]
    assert lt["changed_handled"] == 0.0 and lt["stale"] >= lt["changed"]
    assert lt["false_removals"] == 0.0 and lt["moved_handled"] == 0.0


def test_false_removals_count_unchanged_objects_the_map_removed(scene: Path, tmp_path: Path) -> None:
    s2 = _truth_rows(scene / "session2")
    base = evaluate(_write(tmp_path / "s2", s2), scene / "session2").metrics
    changed = {c["instance"] for c in _changes(scene)}
    counted = {c for c, row in base["per_class"].items() if row["gt"] > 0}
    victims = [r["instance"] for r in s2 if r["instance"] not in changed and r["label"] in counted][:3]
    rows = [{**r, "status": "removed"} if r["instance"] in victims else r for r in s2]
    lt = evaluate(_write(tmp_path / "victims", rows), scene / "session2").metrics["longterm"]
    unchanged = lt["unchanged"]
    # the victims' classes have counted truth, but a victim itself may be barely seen (not counted)
    assert 1 <= lt["falsely_removed"] <= len(victims)
    assert lt["false_removals"] == pytest.approx(lt["falsely_removed"] / unchanged)


# --- the command ---------------------------------------------------------------------------------------


def test_cli_writes_report_and_prints_stable_keys(scene: Path, tmp_path: Path) -> None:
    scan = scene / "session2"
    out = _write(tmp_path / "cli", _truth_rows(scan))
    result = CliRunner().invoke(cli, ["eval", "objects", str(out / "objects"), str(scan), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert set(report) >= STABLE_KEYS
    for key in HEADLINE_KEYS:
        group, _, name = key.rpartition(".")
        assert name in (report[group] if group else report), key
    folder = out / "eval" / "objects"
    assert json.loads((folder / "report.json").read_text()) == report
    md = (folder / "report.md").read_text()
    assert "## per_class" in md and "![top_view](top_view.png)" in md
    assert (folder / "top_view.png").stat().st_size > 10_000
    table = CliRunner().invoke(cli, ["eval", "objects", str(out), str(scan)])
    assert table.exit_code == 0 and "box.ap_50" in table.stdout and "longterm.changed_handled" in table.stdout
