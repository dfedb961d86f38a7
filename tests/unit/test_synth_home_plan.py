"""The large-home generator (pipelines/synth/home_plan.py, home_large.py): what the issue-18 suite asks
of its homes, checked on the unfurnished layouts of every home-large preset × seeds 0–4."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from pipelines.io.config import resolve_config
from pipelines.synth.grid import Grid
from pipelines.synth.home_large import home_layout
from pipelines.synth.layout import PASSABLE_KINDS, Layout, Wall, layout_problem, polygon_area
from pipelines.synth.procedural import Furnisher, _segments_leave
from pipelines.synth.synth_config import PRESETS, SPEC

LARGE = ("home-large", "home-large-free", "home-large-corridor")
CASES = [(p, s) for p in LARGE for s in range(5)]
SMALL = ("closet", "pantry")


@cache
def _layout(preset: str, seed: int) -> Layout:
    return home_layout(resolve_config(SPEC, PRESETS, preset), np.random.default_rng(seed), f"{preset}-{seed}")


def _on_boundary(poly: np.ndarray, p: np.ndarray, tol: float = 1e-3) -> bool:
    a, b = poly, np.roll(poly, -1, axis=0)
    t = np.clip(((p - a) * (b - a)).sum(1) / ((b - a) ** 2).sum(1), 0, 1)
    return bool((np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1) < tol).any())


def _area(layout: Layout, room_id: int) -> float:
    return abs(polygon_area(next(r.polygon for r in layout.rooms if r.id == room_id)))


def _jambs(layout: Layout, wall: Wall, along: tuple[float, float]) -> tuple[float, float]:
    """Wall beside a door at each side, past the face of the walls abutting that end (m)."""
    out = []
    for end, dist in ((wall.start, along[0]), (wall.end, wall.length - along[1])):
        p = np.asarray(end)
        t = max(
            (
                w.thickness
                for w in layout.walls
                if w.id != wall.id and _on_boundary(np.array([w.start, w.end]), p)
            ),
            default=0.0,
        )
        out.append(dist - t / 2)
    return out[0], out[1]


def _free_angle(wall: Wall) -> bool:
    a = math.degrees(wall.azimuth) % 90
    return 3 < a < 87


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_size_rooms_and_categories(preset: str, seed: int) -> None:
    layout = _layout(preset, seed)
    assert layout_problem(layout) is None
    area = sum(abs(polygon_area(r.polygon)) for r in layout.rooms)
    assert 100 <= area <= 250
    assert 10 <= len(layout.rooms) <= 16
    cats = [r.category for r in layout.rooms]
    for c in ("bedroom", "kitchen", "living room", "dining room", "corridor", "laundry", "garage"):
        assert c in cats
    assert 1 <= cats.count("bathroom") <= 2
    assert 2 <= sum(c in SMALL for c in cats) <= 5
    ext = [w.thickness for w in layout.walls if len(w.rooms) == 1]
    inner = [w.thickness for w in layout.walls if len(w.rooms) == 2]
    assert 0.2 <= min(ext) <= max(ext) <= 0.35 and 0.08 <= min(inner) <= max(inner) <= 0.15
    assert layout.rooms[0].category != "garage"  # the robot's floor is the first room's


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_closets_small_narrow_with_one_narrow_door(preset: str, seed: int) -> None:
    layout = _layout(preset, seed)
    grid = Grid.around(layout, 0.02)
    clearance = grid.clearance(grid.free_space(layout))
    for room in (r for r in layout.rooms if r.category in SMALL):
        assert 0.5 <= _area(layout, room.id) <= 1.4
        doors = [(w, o) for w, o in layout.openings if room.id in w.rooms and o.kind in PASSABLE_KINDS]
        assert len(doors) == 1
        wall, door = doors[0]
        assert len(wall.rooms) == 2 and door.kind == "door"
        assert 0.6 <= door.along[1] - door.along[0] <= 0.75
        jambs = _jambs(layout, wall, door.along)
        assert min(jambs) >= 0.08 - 1e-6 and min(jambs) <= 0.2 + 1e-6
        # the robot (radius 0.25 m) never fits wholly inside: nowhere a radius past the door wall's face
        # has it the clearance (it may only lean into the doorway)
        rows, cols = np.nonzero(grid.polygon_mask(np.asarray(room.polygon)))
        u = (np.asarray(wall.end) - wall.start) / wall.length
        rel = grid.to_world(rows, cols) - np.asarray(wall.start)
        off = np.abs(u[0] * rel[:, 1] - u[1] * rel[:, 0])
        assert clearance[rows, cols][off > wall.thickness / 2 + 0.25].max() <= 0.25


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_garage_step_and_wide_door(preset: str, seed: int) -> None:
    layout = _layout(preset, seed)
    (garage,) = [r for r in layout.rooms if r.category == "garage"]
    assert -0.2 <= garage.floor_z <= -0.1
    assert 18 <= _area(layout, garage.id) <= 36
    wide = [
        o
        for w, o in layout.openings
        if w.rooms == (garage.id,) and o.kind == "door" and 2.4 <= o.along[1] - o.along[0] <= 4.8
    ]
    assert len(wide) == 1 and wide[0].z[0] == pytest.approx(garage.floor_z)
    inner = [o for w, o in layout.openings if garage.id in w.rooms and len(w.rooms) == 2 and o.kind == "door"]
    assert inner and all(o.z[0] == 0.0 for o in inner)  # from the house's floor: the step below is wall


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_bay_at_free_angles_with_windows(preset: str, seed: int) -> None:
    """A three-sided bay on the living room: two front corners of 120–150° (the sides at free angles to
    the facade), and a window in each of its three walls."""
    layout = _layout(preset, seed)
    (living,) = [r for r in layout.rooms if r.category == "living room"]
    p = np.asarray(living.polygon)
    e0, e1 = p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p
    interior = 180 - np.degrees(
        np.arctan2(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0], (e0 * e1).sum(1))
    )  # counter-clockwise
    front = p[(interior > 120) & (interior < 150)]
    assert len(front) == 2
    bay = [
        w
        for w in layout.walls
        if w.rooms == (living.id,) and any(_on_boundary(np.array([w.start, w.end]), c) for c in front)
    ]
    assert len(bay) == 3 and sum(_free_angle(w) for w in bay) >= 2
    assert all(any(o.kind == "window" for o in w.openings) for w in bay)


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_wall_rooms_match_polygons(preset: str, seed: int) -> None:
    layout = _layout(preset, seed)
    polys = {r.id: np.asarray(r.polygon) for r in layout.rooms}
    for w in layout.walls:
        pts = [np.asarray(w.start), np.asarray(w.end), (np.asarray(w.start) + w.end) / 2]
        assert all(_on_boundary(polys[r], p, 1e-4) for r in w.rooms for p in pts)
        on = {r for r, poly in polys.items() if _on_boundary(poly, pts[2], 1e-4)}
        assert on == set(w.rooms)


@pytest.mark.parametrize(("preset", "seed"), CASES)
def test_enterable_rooms_reachable(preset: str, seed: int) -> None:
    layout = _layout(preset, seed)
    floor = layout.rooms[0].floor_z
    enterable = {r.id for r in layout.rooms if r.category not in SMALL and r.floor_z == floor}
    links = [w.rooms for w, o in layout.openings if o.kind in PASSABLE_KINDS and len(w.rooms) == 2]
    seen, stack = {layout.rooms[0].id}, [layout.rooms[0].id]
    while stack:
        r = stack.pop()
        for a, b in links:
            other = b if a == r else a if b == r else None
            if other in enterable and other not in seen:
                seen.add(other)
                stack.append(other)
    assert seen == enterable
    assert any(o.kind == "passage" for _, o in layout.openings)


def test_sight_lines_leave_an_l_shaped_room() -> None:
    """The furnisher's visibility on non-convex rooms: a line past the reflex corner leaves the room."""
    ell = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], float)
    start = np.array([[3.5, 1.0], [3.5, 1.0], [1.0, 3.5]])
    end = np.array([[1.0, 3.5], [1.0, 1.0], [1.5, 0.5]])
    assert _segments_leave(start, end, ell).tolist() == [True, False, False]


def test_a_room_with_an_exterior_door_stays_walkable() -> None:
    """The corridor holds the front door (an exterior wall's, leading nowhere the robot can go): the
    furnisher still finds the empty corridor walkable between its doors, so it can be furnished."""
    cfg = resolve_config(SPEC, PRESETS, "home-large")
    layout = _layout("home-large", 0)
    corridor = layout.rooms[0]
    assert corridor.category == "corridor"
    assert any(len(w.rooms) == 1 and o.kind == "door" for w, o in layout.openings if corridor.id in w.rooms)
    furnisher = Furnisher(layout, cfg, np.random.default_rng(0))
    assert furnisher._walkable_room(corridor, furnisher.walkable)
