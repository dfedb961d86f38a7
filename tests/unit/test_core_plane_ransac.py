"""core.plane_ransac: the dominant plane of a cloud with clutter and a rival plane, the same for a seed
whatever else runs (the reason it replaced Open3D's segment_plane), and nearly the same for any seed."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.core.plane_ransac import ransac_plane


def _tilted_floor_with_clutter(n_floor: int = 20000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 4 m floor tilted 2° with 5 mm noise, a smaller table plane 0.7 m above it, uniform clutter."""
    rng = np.random.default_rng(seed)
    normal = np.array([np.sin(np.radians(2.0)), 0.0, np.cos(np.radians(2.0))])
    u = np.cross(normal, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    st = rng.uniform(-2, 2, (n_floor, 2))
    floor = st[:, :1] * u + st[:, 1:] * v + rng.normal(0, 0.005, (n_floor, 1)) * normal
    st = rng.uniform(-0.6, 0.6, (n_floor // 4, 2))
    table = 0.7 * normal + st[:, :1] * u + st[:, 1:] * v + rng.normal(0, 0.005, (n_floor // 4, 1)) * normal
    clutter = rng.uniform(-2, 2, (n_floor, 3))
    return np.concatenate([floor, table, clutter]), normal


def test_finds_the_dominant_plane_with_its_inliers() -> None:
    points, normal = _tilted_floor_with_clutter()
    plane, inliers = ransac_plane(points, 0.02)
    assert np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    angle = np.degrees(np.arccos(abs(plane[:3] @ normal)))
    assert angle < 0.1, angle
    assert abs(plane[3]) < 0.005  # through the origin, not the table's 0.7 m
    floor, table = np.arange(20000), np.arange(20000, 25000)
    assert np.isin(floor, inliers).mean() > 0.999  # 5 mm noise in a ±2 cm band: all but beyond 4σ
    assert not np.isin(table, inliers).any()
    assert len(inliers) < 20000 + 2 * 200  # and about 1 % of the clutter (a 4 cm slab of a 4 m cube)


def test_a_seed_gives_one_result_and_any_seed_nearly_the_same() -> None:
    points, _ = _tilted_floor_with_clutter(seed=1)
    first, first_inliers = ransac_plane(points, 0.02, seed=3)
    again, again_inliers = ransac_plane(points, 0.02, seed=3)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first_inliers, again_inliers)
    for seed in range(4):
        other, _ = ransac_plane(points, 0.02, seed=seed)
        assert np.degrees(np.arccos(min(1.0, abs(other[:3] @ first[:3])))) < 0.02


def test_degenerate_input_has_no_plane() -> None:
    for points in (np.zeros((2, 3)), np.ones((50, 3))):
        plane, inliers = ransac_plane(points, 0.02)
        assert not plane.any() and len(inliers) == 0
