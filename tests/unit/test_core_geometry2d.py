"""Segment cutting and crossing in the floor plane, against closed forms and against shapely."""

from __future__ import annotations

import numpy as np
import shapely

from pipelines.core.geometry2d import segments_cross, subtract_intervals


def test_subtract_intervals_leaves_the_pieces_between_gaps() -> None:
    start, end = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    pieces = subtract_intervals(start, end, [(6.0, 7.0), (2.0, 3.0), (2.5, 4.0)])  # unsorted, overlapping
    np.testing.assert_allclose(pieces[:, :, 0], [[0, 2], [4, 6], [7, 10]])
    np.testing.assert_allclose(pieces[:, :, 1], 0.0)
    assert len(subtract_intervals(start, end, [(-1.0, 11.0)])) == 0  # the whole wall is a gap
    np.testing.assert_allclose(subtract_intervals(start, end, [(8.0, 12.0)])[:, :, 0], [[0, 8]])
    assert subtract_intervals(start, start, []).shape == (0, 2, 2)


def test_segments_cross_walls_not_through_doors() -> None:
    wall = subtract_intervals(np.array([0.0, -2.0]), np.array([0.0, 2.0]), [(1.5, 2.5)])  # door at |y| ≤ 0.5
    assert len(wall) == 2
    origins = np.array([[-1.0, 0.0], [-1.0, 1.5], [-1.0, 1.5], [1.0, 1.0]])
    targets = np.array([[1.0, 0.0], [1.0, 1.5], [-0.5, 1.8], [2.0, 1.0]])
    np.testing.assert_array_equal(segments_cross(origins, targets, wall), [False, True, False, False])


def test_segments_cross_end_points() -> None:
    """A sight line ending on a wall is not blocked; one through a wall's end point is."""
    wall = np.array([[[0.0, 0.0], [0.0, 2.0]]])
    origins = np.array([[-1.0, 1.0], [-1.0, 2.0], [-1.0, 1.0]])
    targets = np.array([[0.0, 1.0], [1.0, 2.0], [1.0, 1.0]])
    np.testing.assert_array_equal(segments_cross(origins, targets, wall), [False, True, True])
    collinear = np.array([[0.0, -1.0]]), np.array([[0.0, 3.0]])
    assert not segments_cross(*collinear, wall)[0]
    assert segments_cross(np.zeros((0, 2)), np.zeros((0, 2)), wall).shape == (0,)
    assert not segments_cross(origins, targets, np.zeros((0, 2, 2))).any()


def test_segments_cross_matches_shapely_in_general_position() -> None:
    rng = np.random.default_rng(11)
    origins, targets = rng.uniform(0, 10, (300, 2)), rng.uniform(0, 10, (300, 2))
    segments = rng.uniform(0, 10, (12, 2, 2))
    walls = shapely.linestrings(segments)
    sight = shapely.linestrings(np.stack([origins, targets], axis=1))
    ref = shapely.intersects(sight[:, None], walls[None]).any(axis=1)
    got = segments_cross(origins, targets, segments)
    assert 0 < got.sum() < len(got)
    np.testing.assert_array_equal(got, ref)
