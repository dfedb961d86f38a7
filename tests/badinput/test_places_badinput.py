"""Bad input to `semmap places`, `places plan-views`, `places simulate` and `eval places`: one line naming
the file, exit 2, nothing written."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipelines.io.tables.objects import OBJECTS
from pipelines.io.tables.places import write_traces
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot

SQUARE = [[0, 0], [4, 0], [4, 4], [0, 4]]


def make_map(root: Path) -> Path:
    rows = [
        {"instance": i, "label": label, "label_index": 0, "probs": [0.9, 0.1], "entropy": 0.3, "score": 0.9,
         "centre": [x, 1.0, 0.5], "size": [0.5, 0.5, 0.5], "yaw": 0.0, "corners_observed": [True] * 8,
         "observations": 3, "views": 3, "first_seen": 0, "last_seen": 2, "session": 1, "status": "active"}
        for i, (label, x) in enumerate([("toilet", 1.0), ("sink", 2.0), ("bed", 3.0)], start=1)
    ]  # fmt: skip
    (root / "objects").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=OBJECTS.schema), root / "objects" / "objects.parquet")
    (root / "places.json").write_text(json.dumps({"places": [{"id": 1, "polygon": SQUARE}]}))
    pq.write_table(pa.table({"t": [0.0, 0.5, 1.0], "x": [1.0, 1.5, 2.0], "y": [2.0] * 3, "yaw": [0.0] * 3}),
                   root / "path.parquet")  # fmt: skip
    return root


def rewrite_objects(edit) -> Callable:
    def build(root: Path) -> Path:
        path = root / "objects" / "objects.parquet"
        table = edit(pq.read_table(path))
        pq.write_table(table, path)
        return path

    return build


def write_places(data: object) -> Callable:
    def build(root: Path) -> Path:
        (root / "places.json").write_text(data if isinstance(data, str) else json.dumps(data))
        return root / "places.json"

    return build


def set_score(value: float) -> Callable:
    def edit(t: pa.Table) -> pa.Table:
        column = pa.array([value] * t.num_rows, pa.float32())
        return t.set_column(t.schema.get_field_index("score"), "score", column)

    return edit


def one_place(polygon: list) -> dict:
    return {"places": [{"id": 1, "polygon": polygon}]}


def no_objects(root: Path) -> Path:
    (root / "objects" / "objects.parquet").unlink()
    return root / "objects" / "objects.parquet"


CASES = [
    ("no objects table", no_objects, "missing"),
    ("no probs column", rewrite_objects(lambda t: t.drop(["probs"])), "missing columns: probs"),
    ("score above 1", rewrite_objects(set_score(2.0)), "scores within [0, 1]"),
    ("places not JSON", write_places("{nope"), "not a places file"),
    ("two-point polygon", write_places(one_place([[0, 0], [1, 1]])), "≥ 3 finite"),
    ("duplicate ids", write_places({"places": [{"id": 1, "polygon": SQUARE}] * 2}), "unique"),
    ("self-crossing polygon", write_places(one_place([[0, 0], [1, 1], [1, 0], [0, 1]])), "simple polygon"),
]


@pytest.mark.parametrize(("name", "breaks", "problem"), CASES, ids=[c[0] for c in CASES])
def test_places_bad_input(tmp_path: Path, name: str, breaks, problem: str) -> None:
    root = make_map(tmp_path / "map")
    bad = breaks(root)
    out = tmp_path / "out"
    result = run_cli("places", root, out, "--places", root / "places.json")
    assert_one_line_error(result, bad, problem)
    assert snapshot(out) == {}


def test_unknown_knowledge_base(tmp_path: Path) -> None:
    root = make_map(tmp_path / "map")
    result = run_cli("places", root, tmp_path / "out", "--set", 'kb="wordnet"')
    assert_one_line_error(result, "--set", "kb")
    assert snapshot(tmp_path / "out") == {}


@pytest.mark.parametrize(
    ("table", "problem"),
    [
        ({"x": [1.0, 2.0]}, "expected columns t, x, y, yaw"),
        ({"t": [0.0, 0.0], "x": [1.0, 2.0], "y": [1.0, 1.0], "yaw": [0.0, 0.0]}, "increasing t"),
        ({"t": [0.0], "x": [1.0], "y": [1.0], "yaw": [0.0]}, "at least 2 steps"),
        ({"t": [0.0, 1.0], "x": [1.0, np.nan], "y": [1.0, 1.0], "yaw": [0.0, 0.0]}, "finite"),
    ],
)
def test_plan_views_bad_path(tmp_path: Path, table: dict, problem: str) -> None:
    root = make_map(tmp_path / "map")
    pq.write_table(pa.table(table), root / "path.parquet")
    out = tmp_path / "views.parquet"
    places = root / "places.json"
    result = run_cli(
        "places", "plan-views", root, "--path", root / "path.parquet", "--places", places, "--out", out
    )
    assert_one_line_error(result, root / "path.parquet", problem)
    assert not out.exists() and not list(tmp_path.glob(".views*"))


@pytest.mark.parametrize(
    ("flag", "value", "problem"),
    [
        ("--horizon", "0", "horizon must be >= 1 (got 0)"),
        ("--fov-deg", "200", "fov_deg must be in (0, 180] (got 200.0)"),
        ("--pan-range-deg", "-5", "pan_range_deg must be in [0, 360] (got -5.0)"),
        ("--pan-speed-deg-s", "0", "pan_speed_deg_s must be > 0 (got 0.0)"),
    ],
)
def test_plan_views_flags_are_checked_like_set(tmp_path: Path, flag: str, value: str, problem: str) -> None:
    root = make_map(tmp_path / "map")
    before, out = snapshot(root), tmp_path / "views.parquet"
    args = ("--path", root / "path.parquet", "--places", root / "places.json", "--out", out, flag, value)
    line = assert_one_line_error(run_cli("places", "plan-views", root, *args), flag, problem)
    assert line == f"error: {flag}: {problem}"
    assert not out.exists() and snapshot(root) == before


def test_plan_views_without_rooms(tmp_path: Path) -> None:
    root = make_map(tmp_path / "map")
    result = run_cli(
        "places", "plan-views", root, "--path", root / "path.parquet", "--out", tmp_path / "v.parquet"
    )
    assert_one_line_error(result, root / "floorplan", "no rooms")


def test_places_simulate_needs_a_synthetic_layout(tiny_scan: Path, tmp_path: Path) -> None:
    before = snapshot(tiny_scan)
    result = run_cli("places", "simulate", tiny_scan, tmp_path / "out")
    assert_one_line_error(result, tiny_scan / "gt" / "layout.json", "missing")
    assert snapshot(tiny_scan) == before and not (tmp_path / "out").exists()


def test_eval_places_needs_the_traces(tiny_scan: Path, tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    result = run_cli("eval", "places", tmp_path / "out", tiny_scan)
    assert_one_line_error(result, tmp_path / "out" / "places_sim" / "traces.parquet", "missing")
    assert snapshot(tmp_path / "out") == {}


def _traces(folder: Path, rooms: int) -> Path:
    """A one-policy, two-step traces table of `rooms` rooms in folder/places_sim/."""
    cats = np.array([0, -1])
    trace = {"t": [0.0, 0.5], "distance": [0.0, 0.1], "place": [0, 0], "pred": cats,
             "pred_all": np.tile(cats[:, None], (1, rooms)), "entropy": [0.0, 0.0], "pan": [0.0, 0.0],
             "gain": [0.0, 0.0]}  # fmt: skip
    write_traces({"mdp": trace}, ["kitchen"], folder / "places_sim")
    return folder


def test_eval_places_needs_the_truth_layout(tiny_scan: Path, tmp_path: Path) -> None:
    out = _traces(tmp_path / "out", 1)
    before = snapshot(out)
    result = run_cli("eval", "places", out, tiny_scan)
    assert_one_line_error(result, tiny_scan / "gt" / "layout.json", "missing")
    assert snapshot(out) == before


def test_eval_places_rejects_traces_of_another_scan(tiny_scan: Path, tmp_path: Path) -> None:
    """Traces whose rooms are not GT's rooms name the traces table."""
    layout = {"walls": [], "rooms": [{"id": 1, "polygon": [[0, 0], [1, 0], [1, 1]], "category": "kitchen"}]}
    (tiny_scan / "gt").mkdir(exist_ok=True)
    (tiny_scan / "gt" / "layout.json").write_text(json.dumps(layout))
    out = _traces(tmp_path / "out", 3)
    before = snapshot(out)
    result = run_cli("eval", "places", out, tiny_scan)
    assert_one_line_error(result, out / "places_sim" / "traces.parquet", "traces of 3 rooms, the truth has 1")
    assert snapshot(out) == before


def test_the_unbroken_map_is_categorized_as_one_place(tmp_path: Path) -> None:
    """Without rooms or a places file the whole map is one place; without a manifest the label set is the
    objects' own labels (toilet and sink outweigh the bed)."""
    root = make_map(tmp_path / "map")
    result = run_cli("places", root, tmp_path / "out", "--json", "-q")
    assert result.exit_code == 0, result.output
    rows = pq.read_table(tmp_path / "out" / "places" / "places.parquet").to_pylist()
    assert len(rows) == 1 and rows[0]["name"] == "map" and rows[0]["objects"] == 3
    assert rows[0]["category"] == "bathroom"
    assert json.loads(result.stdout)["counts"]["places_source"] == "whole map"
