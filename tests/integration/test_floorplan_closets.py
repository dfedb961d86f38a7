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


def test_closets_are_rooms_and_a_closet_door_seen_whole_is_a_door(matches: tuple[dict, list[dict]]) -> None:
    # measured: rooms F1 0.889 (both closets, IoU 0.86–0.88; the kitchen, its east wall behind the
    # refrigerator never seen, is missed), doors F1 0.889 (4 of 5, no false door)
    report, rows = matches
    assert all(matched(rows, "room", k) for k in CLOSET_ROOMS)
    assert report["rooms"]["f1"] >= 0.75
    assert matched(rows, "door", CLOSET_DOORS[0])
    assert report["doors"]["f1_50"] >= 0.8


@pytest.mark.xfail(
    reason="the second closet's door is seen from ≥ 1 m only without its lintel in view, where the door"
    " splits the wall into 13 and 25 cm jambs that patches.py drops (split_gap_m, then mask_min_width_m);"
    " it is then a window seen from 0.3 m above 1.15 m. A jamb rule in patches.py (a piece of a split"
    " patch kept down to 8 cm) makes it a door (measured); see docs/floorplan.md",
    strict=True,
)
def test_a_closet_door_behind_narrow_jambs_is_a_door(matches: tuple[dict, list[dict]]) -> None:
    assert matched(matches[1], "door", CLOSET_DOORS[1])
