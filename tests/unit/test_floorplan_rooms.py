"""Room polygons from the wall graph, and the graph-only connectors that close gaps observed walls bound."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from pipelines.floorplan.refine import PlanWall, is_room, merge_openings, room_connectors, room_polygons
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


def test_a_partition_that_stops_short_of_the_wall_it_meets_splits_the_room() -> None:
    # A 6 × 4 m box with a partition from the floor wall up to y = 2.6: the 1.4 m left to the top wall
    # (a doorway by the corner, never seen as wall) is closed along the partition's own line.
    config = defaults()
    w = [*box_without_top_middle((3.0, 3.0)), *walls(((3, 0), (3, 2.6)))]
    assert np.allclose(sorted(r.area for r in room_polygons(w, config)), [12.0, 12.0])
    # ... but not when it points at the wall from farther than room_bridge_m
    short = [*box_without_top_middle((3.0, 3.0)), *walls(((3, 0), (3, 3.9 - config["room_bridge_m"])))]
    assert np.allclose([r.area for r in room_polygons(short, config)], [24.0])


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.1, 0.1), st.floats(-0.02, 0.02))
def test_the_partition_closes_its_rooms_whatever_the_rounding_of_the_junction(
    dy_right: float, dy_left: float, dx: float, lean: float
) -> None:
    # The wall it runs into slanted by up to 1°, the partition moved and leaning: the junction point is
    # not exactly representable, and the rooms must not depend on how its last bit rounds.
    y6, y0, x = 4.0 + dy_right, 4.0 + dy_left, 3.0 + dx
    w = walls(
        ((0, 0), (6, 0)), ((6, 0), (6, y6)), ((6, y6), (0, y0)), ((0, y0), (0, 0)), ((x, 0), (x + lean, 2.6))
    )
    assert len(room_polygons(w, defaults())) == 2


def test_a_connector_that_would_cross_a_wall_is_not_made() -> None:
    # A wall across the gap's line (x = 3, from y = 3 to 5) blocks the bridge between the two top pieces.
    # The pieces may run into that wall (T-junctions: 2 cm through it, so the union nodes them), never across.
    w = [*box_without_top_middle((2.0, 4.2)), *walls(((3, 3), (3, 5)))]
    links = room_connectors(w, defaults())
    assert links

    def inner(c: LineString) -> LineString:
        a, b = np.asarray(c.coords)
        v = (b - a) / np.linalg.norm(b - a)
        return LineString([a + 0.021 * v, b - 0.021 * v])

    assert not any(inner(c).crosses(LineString([x.start, x.end])) for c in links for x in w)
    assert all(c.length <= 1.2 + 0.02 + 1e-9 for c in links if abs(c.coords[0][1] - 4.0) < 1e-9)


def test_a_closet_enclosed_by_walls_is_a_room() -> None:
    # a 4 × 3 m room with a 0.8 × 0.8 m closet in its corner (the closet's door is an opening on its wall)
    w = walls(
        ((0, 0), (4, 0)), ((4, 0), (4, 2.2)), ((4, 2.2), (4, 3)), ((4, 3), (3.2, 3)), ((3.2, 3), (0, 3)),
        ((0, 3), (0, 0)), ((3.2, 3), (3.2, 2.2)), ((3.2, 2.2), (4, 2.2)),
    )  # fmt: skip
    areas = sorted(r.area for r in room_polygons(w, defaults()))
    assert np.allclose(areas, [0.64, 12 - 0.64])


def test_a_pantry_half_a_metre_wide_is_a_room() -> None:
    # 0.52 m between its walls' centres (0.44 m inside), measured 0.47 m: 0.77 m², a room
    w = walls(((0, 0), (0.47, 0)), ((0.47, 0), (0.47, 1.63)), ((0.47, 1.63), (0, 1.63)), ((0, 1.63), (0, 0)))
    assert np.allclose([r.area for r in room_polygons(w, defaults())], [0.47 * 1.63])


def test_slivers_of_the_wall_graph_are_not_rooms() -> None:
    config = defaults()
    # a thin triangle between two nearly collinear walls (6 m long, 0.4 m apart at the wide end: 1.2 m²)
    assert room_polygons(walls(((0, 0), (6, 0)), ((6, 0), (6, 0.4)), ((6, 0.4), (0, 0))), config) == []
    # the gap between a wall's two faces: a 4 m × 0.12 m strip
    strip = walls(((0, 0), (4, 0)), ((4, 0), (4, 0.12)), ((4, 0.12), (0, 0.12)), ((0, 0.12), (0, 0)))
    assert room_polygons(strip, config) == []
    # a square of 0.45 m² (a pillar's or a duct's outline): below min_room_area_m2
    tiny = walls(
        ((0, 0), (0.67, 0)), ((0.67, 0), (0.67, 0.67)), ((0.67, 0.67), (0, 0.67)), ((0, 0.67), (0, 0))
    )
    assert room_polygons(tiny, config) == []


def test_a_room_needs_walls_around_most_of_it() -> None:
    square = Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    config = defaults()
    assert is_room(square, LineString([(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)]).buffer(0.02), config)
    assert not is_room(square, LineString([(0, 0), (1, 0), (1, 0.6)]).buffer(0.02), config)  # 40 % on walls


def test_a_window_over_a_door_is_the_door_seen_over_furniture() -> None:
    # one face saw the doorway reach the floor, the other saw a bed's end against the wall below it
    merged = merge_openings([("door", 1.0, 1.9, 0.0, 2.0, 50), ("window", 1.05, 1.85, 0.6, 2.0, 40),
                               ("window", 2.5, 3.5, 0.9, 2.1, 30)])  # fmt: skip
    assert [m[0] for m in merged] == ["door", "window"] and merged[1][1] == 2.5
