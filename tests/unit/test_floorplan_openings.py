"""Openings from see-through votes: doors reach the floor within its uncertainty and show free space at
floor level beyond the wall, windows do not; each is the rectangle fitted into its hole cells, and invalid
depth outside the depth sensor's field of view is no evidence."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pipelines.core.plane_space import plane_to_pps
from pipelines.floorplan.fusion import WallFace
from pipelines.floorplan.openings import (
    VoteGrid,
    across_plane_sigma,
    cast_votes,
    classify,
    extract_openings,
    first_wall_hit,
    largest_rectangle,
    nearest_around,
)
from pipelines.floorplan.wall_points import grid_rays
from tests.unit.test_floorplan_patches import CAMERA, R_LOOK_Y, defaults

FLOOR_SIGMA = 0.01  # the floor height's std of a synthetic scan (measured 0.006–0.012 m)
LEVEL_BAND = 0.12  # cast_votes casts no surface vote this close to the floor (floor + 0.02 + level_band_m)


FACE_COV = np.diag([1e-6, 1e-6, 0.01**2])  # a wall placed to 1 cm


def grid_with_hole(
    s: tuple[float, float],
    z: tuple[float, float],
    *more: tuple,
    floor_seen: bool = True,
    unseen: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> VoteGrid:
    """A 4 m × 2.5 m wall face voted on every 2 cm, see-through inside the rectangle s × z (and inside each
    further (s, z) rectangle of `more`), the floor beyond seen through the holes when `floor_seen`; wall
    surface casts no vote below LEVEL_BAND (as in cast_votes), and nothing votes inside `unseen`."""
    ss, zz = np.meshgrid(np.arange(0.01, 4.0, 0.02), np.arange(0.01, 2.5, 0.02))
    ss, zz = ss.ravel(), zz.ravel()
    hole = np.zeros(ss.shape, bool)
    for (s0, s1), (z0, z1) in ((s, z), *more):
        hole |= (ss > s0) & (ss < s1) & (zz > z0) & (zz < z1)
    vote = hole | (zz > LEVEL_BAND)
    if unseen is not None:
        (s0, s1), (z0, z1) = unseen
        vote &= ~((ss > s0) & (ss < s1) & (zz > z0) & (zz < z1))
    g = VoteGrid(0.05)
    for _ in range(3):
        g.add(ss[vote], zz[vote], hole[vote], (hole & floor_seen)[vote])
    return g


def test_a_hole_reaching_the_floor_is_a_door_and_one_above_it_a_window() -> None:
    cfg = defaults()
    door = extract_openings(grid_with_hole((1.0, 1.9), (0.12, 2.05)), 0.0, cfg)
    window = extract_openings(grid_with_hole((2.0, 3.2), (0.9, 2.1)), 0.0, cfg)
    assert len(door) == 1 and len(window) == 1
    kind, z0, z1 = classify(door[0], 0.0, FLOOR_SIGMA, 2.5, cfg)
    assert kind == "door" and z0 == 0.0 and abs(z1 - 2.05) < 0.06
    assert abs(door[0].s0 - 1.0) < 0.06 and abs(door[0].s1 - 1.9) < 0.06
    # the floor of the next room is seen through the window too, but wall observed below stops it at 0.9 m
    kind, z0, _ = classify(window[0], 0.0, FLOOR_SIGMA, 2.5, cfg)
    assert kind == "window" and abs(z0 - 0.9) < 0.06


def test_a_door_whose_lower_part_was_unseen_is_a_door_when_the_floor_is_seen_beyond_it() -> None:
    # a closet door seen at grazing angles or over furniture: its lower 30 cm got no votes at all
    cfg = defaults()
    (box,) = extract_openings(
        grid_with_hole((1.0, 1.65), (0.3, 2.0), unseen=((0.9, 1.75), (0.0, 0.3))), 0.0, cfg
    )
    assert abs(box.z0 - 0.3) < 0.06 and box.open_bottom
    assert classify(box, 0.0, FLOOR_SIGMA, 2.5, cfg)[:2] == ("door", 0.0)


def test_a_hole_to_the_floor_with_no_free_space_seen_beyond_is_not_a_door() -> None:
    # full-height glass to the outside: see-through (invalid depth) but no floor seen through it
    cfg = defaults()
    (box,) = extract_openings(grid_with_hole((1.0, 1.9), (0.02, 2.05), floor_seen=False), 0.0, cfg)
    assert box.floor_votes == 0 and classify(box, 0.0, FLOOR_SIGMA, 2.5, cfg)[0] == "window"


def test_the_floor_tolerance_is_k_sigma_of_the_floor_height() -> None:
    # observed wall up to 0.25 m below the hole: a window under a well-known floor, within 3 σ of a vague one
    cfg = defaults()
    (box,) = extract_openings(grid_with_hole((1.0, 1.9), (0.25, 2.05)), 0.0, cfg)
    assert classify(box, 0.0, FLOOR_SIGMA, 2.5, cfg)[0] == "window"
    assert classify(box, 0.0, 0.1, 2.5, cfg)[0] == "door"


def test_scattered_dropouts_are_not_openings() -> None:
    rng = np.random.default_rng(0)
    ss, zz = rng.uniform(0, 4, 40000), rng.uniform(0, 2.5, 40000)
    g = VoteGrid(0.05)
    g.add(ss, zz, rng.random(40000) < 0.05)
    assert extract_openings(g, 0.0, defaults()) == []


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
    (box,) = extract_openings(g, 0.0, cfg)
    assert abs(box.z1 - 2.1) < 0.06 and not box.open_top
    g.counts[:, :, round(1.5 / 0.05) - g.origin[1] :] = 0  # nothing seen above 1.5 m
    (box,) = extract_openings(g, 0.0, cfg)
    assert box.open_top and classify(box, 0.0, FLOOR_SIGMA, 2.5, cfg)[2] == 2.5


def test_the_largest_rectangle_is_the_largest_all_true_block() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        m = rng.random((rng.integers(1, 8), rng.integers(1, 8))) < rng.uniform(0.3, 0.95)
        spans = [list(itertools.combinations(range(k + 1), 2)) for k in m.shape]
        best = max(
            [
                (i1 - i0) * (j1 - j0)
                for (i0, i1), (j0, j1) in itertools.product(*spans)
                if m[i0:i1, j0:j1].all()
            ],
            default=0,
        )
        i0, i1, j0, j1 = largest_rectangle(m)
        assert (i1 - i0) * (j1 - j0) == best and m[i0:i1, j0:j1].all()


def test_a_door_with_the_floor_seen_beside_it_is_the_door_not_the_bounding_box() -> None:
    # at wide angles the floor of the next room is seen through the doorway below the wall beside it
    cfg = defaults()
    (door,) = extract_openings(grid_with_hole((1.0, 1.9), (0.12, 2.05), ((0.2, 2.6), (0.12, 0.5))), 0.0, cfg)
    assert classify(door, 0.0, FLOOR_SIGMA, 2.5, cfg)[0] == "door"
    assert abs(door.s0 - 1.0) < 0.06 and abs(door.s1 - 1.9) < 0.06 and abs(door.z1 - 2.05) < 0.06


def test_a_dropout_ring_around_a_wall_is_not_an_opening_spanning_it() -> None:
    # what a sensor's dropouts leave on a wall: a dark toe kick along the floor, the top of the view and one
    # end; connected, their bounding box is the whole wall, but no rectangle in them is an opening
    g = grid_with_hole((0.0, 4.0), (0.0, 0.2), ((0.0, 4.0), (2.25, 2.5)), ((0.0, 0.3), (0.0, 2.5)))
    assert extract_openings(g, 0.0, defaults()) == []


def test_an_opening_extends_over_cells_no_ray_decided() -> None:
    # the right part of a window's lower half was never seen (occluded, out of view): unobserved is not wall
    cfg = defaults()
    g = grid_with_hole((2.0, 3.2), (0.9, 2.1))
    lo, hi = g.origin
    g.counts[
        :, round(2.5 / 0.05) - lo : round(3.2 / 0.05) - lo, round(0.9 / 0.05) - hi : round(1.8 / 0.05) - hi
    ] = 0
    (box,) = extract_openings(g, 0.0, cfg)
    assert abs(box.s0 - 2.0) < 0.06 and abs(box.s1 - 3.2) < 0.06 and abs(box.z0 - 0.9) < 0.06


def test_the_dead_border_of_a_depth_image_is_no_evidence() -> None:
    depth = np.full((30, 40), 2.0, np.float32)
    depth[:3] = 0.0  # rows the sensor never measures
    depth[:, -5:] = 0.0
    depth[10:22, 10:24] = 0.0  # a window inside the view
    near = nearest_around(depth)
    assert np.all(near[:3] == 0.0) and np.all(near[:, -5:] == 0.0)
    assert np.isinf(near[14:18, 14:20]).all() and np.all(near[3:, :35][depth[3:, :35] > 0] == 2.0)


def test_invalid_depth_votes_hole_inside_the_view_and_nothing_in_its_dead_border() -> None:
    cfg = defaults(sample_width=CAMERA.width)
    pps = plane_to_pps(np.array([0.0, -1.0, 0.0]), 0.0)  # the wall y = 3 (offset 0 from its anchor)
    face = WallFace(1, np.array([0.0, 3.0]), pps, FACE_COV, [-2.0, 2.0], [0.0, 2.5], votes=VoteGrid(0.05))
    rays = grid_rays(CAMERA, 1).reshape(-1, 3)
    centre = np.array([0.0, 0.0, 1.2])
    depth = np.full((CAMERA.height, CAMERA.width), 3.0, np.float32)  # the wall seen head-on
    depth[:20] = 0.0  # dead border along the top of the image
    depth[100:160, 120:200] = 0.0  # glass
    cast_votes(face, rays @ R_LOOK_Y.T, np.linalg.norm(rays, axis=1), centre, depth.ravel(),
               nearest_around(depth).ravel(), np.full(len(rays), np.inf), (0.0, 2.6), cfg)  # fmt: skip
    surface, hole, _ = face.votes.counts
    z_hole = (face.votes.origin[1] + np.flatnonzero(hole.sum(axis=0))) * 0.05
    z_top = centre[2] + 3.0 * (CAMERA.cy - 20) / CAMERA.fy  # the lowest dead row meets the wall here
    assert hole.sum() > 0 and z_hole.max() < z_top - 0.2
    assert not (surface + hole)[:, round(z_top / 0.05) + 1 - face.votes.origin[1] :].any()


def test_surface_voted_at_the_foot_of_a_doorway_is_the_floor_not_a_sill() -> None:
    # before the floor height is known, the floor just in front of the wall votes surface on its lowest cells;
    # the floor's estimate is its lowest strong 2 cm level, 3 cm low in the synthetic homes
    cfg = defaults()
    g = grid_with_hole((1.0, 1.9), (0.12, 2.05))
    ss, zz = np.meshgrid(np.arange(1.01, 1.9, 0.02), [0.01, 0.03])
    for _ in range(10):
        g.add(ss.ravel(), zz.ravel(), np.zeros(ss.size, bool))
    (door,) = extract_openings(g, -0.03, cfg)
    assert classify(door, -0.03, FLOOR_SIGMA, 2.5, cfg)[0] == "door"


def wall_face(y: float, s_range: tuple[float, float]) -> WallFace:
    """The wall y = `y` facing the origin (−y normal), s measured along it from x = 0, z 0–2.5 m."""
    pps = plane_to_pps(np.array([0.0, -1.0, 0.0]), 0.0)
    return WallFace(1, np.array([0.0, y]), pps, FACE_COV, list(s_range), [0.0, 2.5], votes=VoteGrid(0.05))


def test_invalid_depth_behind_a_known_wall_in_front_is_that_wall_not_glass() -> None:
    # a camera in a doorway, 0.15 m from the wall beside it: that wall is below the sensor's range and
    # reads invalid over half the image, no valid depth near; the wall 1.5 m beyond it gets no glass vote
    cfg = defaults(sample_width=CAMERA.width)
    far, near_wall = wall_face(1.5, (-3.0, 3.0)), wall_face(0.15, (-3.0, 0.0))
    rays = grid_rays(CAMERA, 1).reshape(-1, 3)
    rays_w, centre = rays @ R_LOOK_Y.T, np.array([0.0, 0.0, 1.2])
    depth = np.full((CAMERA.height, CAMERA.width), 1.5, np.float32)
    depth[:, : CAMERA.width // 2] = 0.0  # the near wall's half of the view (x < 0)
    depth = depth.ravel()
    first = first_wall_hit([far, near_wall], rays_w, centre, depth == 0, cfg["max_depth_m"])
    assert np.allclose(first[depth == 0], 0.15, atol=1e-6) and np.isinf(first[depth > 0]).all()
    cast_votes(far, rays_w, np.linalg.norm(rays, axis=1), centre, depth,
               np.full(depth.shape, np.inf), first, (0.0, 2.6), cfg)  # fmt: skip
    assert far.votes.counts[1].sum() == 0 and far.votes.counts[0].sum() > 0


def test_a_hit_just_behind_a_wall_seen_at_grazing_incidence_is_no_hole() -> None:
    # at 75° incidence a wall plane 5 cm off puts the depth 0.19 m behind it along the ray, more than the
    # 0.15 m margin: behind is measured across the plane, so it does not vote hole; 0.3 m behind does
    cfg = defaults()
    a = np.radians(75.0)
    ray = np.array([[np.sin(a), np.cos(a), 0.0]])  # unit length, 75° from the wall's normal
    t = 1.0 / np.cos(a)
    votes = []
    for behind_m in (0.05, 0.3):
        face = wall_face(1.0, (-5.0, 5.0))
        depth = np.array([t + behind_m / np.cos(a)])
        cast_votes(face, ray, np.ones(1), np.array([0.0, 0.0, 1.2]), depth, np.full(1, np.inf),
                   np.full(1, np.inf), (0.0, 2.6), cfg)  # fmt: skip
        votes.append(face.votes.counts[:2].sum(axis=(1, 2)))
    assert votes[0].tolist() == [0, 0] and votes[1].tolist() == [0, 1]


def test_an_opening_exactly_the_minimum_wide_is_kept_wherever_it_lies_on_the_grid() -> None:
    # 8 cells of 5 cm = opening_min_width_m: (k + 8)·0.05 − k·0.05 rounds below 0.4 for half the k
    cfg = defaults()
    assert cfg["opening_min_width_m"] == 8 * 0.05
    for k in range(10, 30):
        s = (k * 0.05, (k + 8) * 0.05)
        (box,) = extract_openings(grid_with_hole(s, (0.9, 2.1)), 0.0, cfg)
        assert abs(box.s1 - box.s0 - 0.4) < 1e-9


def test_a_heading_error_that_turns_a_corner_behind_the_wall_votes_no_hole() -> None:
    # the side wall x = 3 meets the wall y = 3 at a corner; a camera at (0, 0, 1.2) sees the side wall at
    # y = 2.9 (10 cm in front of the corner) through a heading 6° off: turned by it, that point lies 0.2 m
    # behind the wall's plane, beyond the 0.15 m margin. With exact poses that reads as a hole; with the
    # frame's heading σ of 4° it lies within 2σ of the plane across it, and votes nothing
    cfg = defaults()
    yaw = np.radians(6.0)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    a = R @ np.array([3.0, 2.9, 0.0])  # where the wrong heading puts the point seen from the camera
    assert a[1] > 3.0 + cfg["opening_margin_m"]
    depth, ray = np.array([a[1]]), (a / a[1])[None]  # z = 1 rays: the depth is along the camera's y
    cov = np.diag([0.05**2] * 3 + [np.radians(0.5) ** 2] * 2 + [np.radians(4.0) ** 2])
    holes = []
    for c in (None, cov):
        face = wall_face(3.0, (-5.0, 5.0))
        cast_votes(face, ray, np.array([np.linalg.norm(ray)]), np.array([0.0, 0.0, 1.2]), depth,
                   np.full(1, np.inf), np.full(1, np.inf), (0.0, 2.6), cfg, c)  # fmt: skip
        holes.append(int(face.votes.counts[1].sum()))
    assert holes == [1, 0]


def test_the_across_plane_sigma_matches_monte_carlo() -> None:
    rng = np.random.default_rng(1)
    cov = np.diag(
        [0.04**2, 0.03**2, 0.01**2, np.radians(0.5) ** 2, np.radians(0.5) ** 2, np.radians(3.0) ** 2]
    )
    n, a = np.array([0.0, -1.0, 0.0]), np.array([[1.5, 2.5, 0.4]])
    xi = rng.multivariate_normal(np.zeros(6), cov, 100_000)
    moved = a + xi[:, :3] + np.cross(xi[:, 3:], a)  # δt + δφ × a
    expected = np.sqrt(np.var(moved @ n) + 0.02**2)
    assert across_plane_sigma(a, n, cov, 0.02**2)[0] == pytest.approx(expected, rel=0.01)
