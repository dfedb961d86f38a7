"""Closets come out as rooms and their doors as doors: a small home of 3 rooms and 2 closets (1.05 and
1.1 m², 0.65–0.67 m doors, jambs 12–13 cm inside, one window with its bottom at 0.9 m), rendered at
160×120 with amcl-like poses (layouts/closets.json)."""

from __future__ import annotations

from pathlib import Path

import pytest

from eval.floorplan import evaluate
from pipelines.floorplan import CONFIG, PRESETS, Inputs, run
from pipelines.io.config import resolve_config
from pipelines.io.scan_reader import Scan
from tests.integration.test_floorplan import invoke

LAYOUT = Path(__file__).parent / "layouts" / "closets.json"
CLOSET_ROOMS = (3, 4)  # indices of the closets in the layout's rooms
CLOSET_DOORS = (1, 2)  # indices of their doors in the layout's openings (wall order)


@pytest.fixture(scope="module")
def matches(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, list[dict]]:
    """The report and the per-item matches of the floor plan of the closets layout (300 frames)."""
    root = tmp_path_factory.mktemp("closets")
    scan = root / "scan"
    code, out = invoke(
        "synth", scan, "--layout", LAYOUT, "--frames", 300, "--width", 160, "--height", 120,
        "--poses", "amcl-like", "-q",
    )  # fmt: skip
    assert code == 0, out
    run(Inputs(Scan.open(scan)), root / "out", resolve_config(CONFIG, PRESETS), force=True)
    report = evaluate(root / "out", scan)
    return report.metrics, report.match_table.to_pylist()


def matched(rows: list[dict], element: str, truth: int) -> bool:
    return any(r["element"] == element and r["truth"] == truth and r["outcome"] == "matched" for r in rows)


def test_closets_are_rooms_and_closet_door_2_is_a_door(matches: tuple[dict, list[dict]]) -> None:
    # measured (160×120, 300 frames, amcl-like; the planner gives the closets no viewpoint): walls F1@0.5
    # 0.973, rooms F1 1.0 (both closets), doors 1.0 (both closet doors doors), windows 1.0
    report, rows = matches
    assert all(matched(rows, "room", k) for k in CLOSET_ROOMS)
    assert matched(rows, "door", CLOSET_DOORS[1])
    assert report["walls"]["f1_50"] >= 0.9
    assert report["rooms"]["f1"] >= 0.8
    assert report["doors"]["f1_50"] >= 0.8
    assert report["windows"]["f1_50"] >= 0.5


def test_a_closet_door_seen_at_an_angle_is_a_door(matches: tuple[dict, list[dict]]) -> None:
    """Closet door 1 (y = 4) is seen from the living room at 60–65° through the doorway; its west jamb's
    reveal used to vote wall surface over the door's lowest 0.25–0.45 m and make it a window from 0.45 m
    (docs/floorplan.md, step 6) on the render whose path drove into the closet doorway."""
    assert matched(matches[1], "door", CLOSET_DOORS[0])
