"""Room polygons from the wall graph, and the graph-only connectors that close gaps observed walls bound."""

from __future__ import annotations

import numpy as np

from pipelines.floorplan.refine import PlanWall, room_connectors, room_polygons
from pipelines.floorplan.thickness import Thickness
from tests.unit.test_floorplan_patches import defaults


def walls(*segments: tuple[tuple[float, float], tuple[float, float]]) -> list[PlanWall]:
    th = Thickness(0.15, float("nan"), False)
    return [
        PlanWall(k, np.array(a, float), np.array(b, float), 0.0, 2.5, th, None, 5)
        for k, (a, b) in enumerate(segments)
    ]


def box_without_top_middle(gap: tuple[float, float]) -> list[PlanWall]:
    """A 6 × 4 m room whose top wall was seen only left and right of the gap (x0, x1)."""
    x0, x1 = gap
    return walls(((0, 0), (6, 0)), ((6, 0), (6, 4)), ((6, 4), (x1, 4)), ((x0, 4), (0, 4)), ((0, 4), (0, 0)))


def test_a_gap_between_two_collinear_walls_closes_the_room() -> None:
    rooms = room_polygons(box_without_top_middle((2.0, 4.2)), defaults())
    assert len(rooms) == 1
    assert abs(rooms[0].area - 24.0) < 1e-6


def test_a_gap_wider_than_room_bridge_stays_open() -> None:
    config = defaults()
    assert room_polygons(box_without_top_middle((1.0, 1.0 + config["room_bridge_m"] + 0.5)), config) == []


def test_a_wall_never_seen_is_not_invented() -> None:
    # Three sides seen, the top not at all: nothing on its line bounds the gap.
    u = walls(((0, 4), (0, 0)), ((0, 0), (6, 0)), ((6, 0), (6, 4)))
    assert room_connectors(u, defaults()) == []
    assert room_polygons(u, defaults()) == []


def test_ends_that_stop_short_of_each_other_are_joined() -> None:
    # The right wall's centreline stops 0.1 m short of the corner where the others meet.
    w = walls(((0, 0), (6, 0)), ((6, 0.1), (6, 4)), ((6, 4), (0, 4)), ((0, 4), (0, 0)))
    rooms = room_polygons(w, defaults())
    assert len(rooms) == 1
    assert abs(rooms[0].area - 24.0) < 0.5


def test_a_connector_that_would_cross_a_wall_is_not_made() -> None:
    # A wall across the gap's line (x = 3, from y = 3 to 5) blocks the bridge between the two top pieces.
    w = [*box_without_top_middle((2.0, 4.2)), *walls(((3, 3), (3, 5)))]
    assert all(c.length < 1.0 for c in room_connectors(w, defaults()))
