"""Openings from see-through votes: doors reach the floor, windows do not."""

from __future__ import annotations

import numpy as np

from pipelines.floorplan.openings import VoteGrid, classify, extract_openings
from tests.unit.test_floorplan_patches import defaults


def grid_with_hole(s: tuple[float, float], z: tuple[float, float]) -> VoteGrid:
    """A 4 m × 2.5 m wall face voted on every 2 cm, see-through inside the rectangle s × z."""
    ss, zz = np.meshgrid(np.arange(0.01, 4.0, 0.02), np.arange(0.01, 2.5, 0.02))
    ss, zz = ss.ravel(), zz.ravel()
    hole = (ss > s[0]) & (ss < s[1]) & (zz > z[0]) & (zz < z[1])
    g = VoteGrid(0.05)
    for _ in range(3):
        g.add(ss, zz, hole)
    return g


def test_a_hole_reaching_the_floor_is_a_door_and_one_above_it_a_window() -> None:
    cfg = defaults()
    door = extract_openings(grid_with_hole((1.0, 1.9), (0.12, 2.05)), cfg)
    window = extract_openings(grid_with_hole((2.0, 3.2), (0.9, 2.1)), cfg)
    assert len(door) == 1 and len(window) == 1
    kind, z0, z1 = classify(door[0], 0.0, 2.5, cfg)
    assert kind == "door" and z0 == 0.0 and abs(z1 - 2.05) < 0.06
    assert abs(door[0].s0 - 1.0) < 0.06 and abs(door[0].s1 - 1.9) < 0.06
    kind, z0, _ = classify(window[0], 0.0, 2.5, cfg)
    assert kind == "window" and abs(z0 - 0.9) < 0.06


def test_scattered_dropouts_are_not_openings() -> None:
    rng = np.random.default_rng(0)
    ss, zz = rng.uniform(0, 4, 40000), rng.uniform(0, 2.5, 40000)
    g = VoteGrid(0.05)
    g.add(ss, zz, rng.random(40000) < 0.05)
    assert extract_openings(g, defaults()) == []


def test_the_vote_grid_grows_in_every_direction() -> None:
    g = VoteGrid(0.1)
    g.add(np.array([0.05]), np.array([0.05]), np.array([False]))
    g.add(np.array([-1.05, 2.0]), np.array([-0.5, 3.0]), np.array([True, True]))
    assert g.counts.sum() == 3 and g.counts[1].sum() == 2
    assert tuple(g.origin) == (-11, -5)


def test_an_opening_grows_through_unobserved_cells_up_to_observed_wall() -> None:
    cfg = defaults()
    g = grid_with_hole((2.0, 3.2), (0.9, 2.1))
    g.counts[:, :, round(1.5 / 0.05) - g.origin[1] : round(2.1 / 0.05) - g.origin[1]] = 0  # top never seen
    (box,) = extract_openings(g, cfg)
    assert abs(box.z1 - 2.1) < 0.06 and not box.open_top
    g.counts[:, :, round(1.5 / 0.05) - g.origin[1] :] = 0  # nothing seen above 1.5 m
    (box,) = extract_openings(g, cfg)
    assert box.open_top and classify(box, 0.0, 2.5, cfg)[2] == 2.5
