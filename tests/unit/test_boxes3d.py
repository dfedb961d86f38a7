"""Oriented 3D boxes of pipelines/core/boxes3d.py against closed forms and Monte Carlo."""

import numpy as np

from pipelines.core.boxes3d import (
    box_corners,
    iou_3d,
    iou_matrix,
    points_in_box,
    ray_box_intervals,
    yaw_rotation,
)


def test_corners_follow_the_documented_order_and_extent():
    c = box_corners(np.array([1.0, 2.0, 0.5]), np.array([2.0, 1.0, 1.0]), np.pi / 2)
    # yaw 90°: the box's x axis is world y
    assert np.allclose(c[0], [1.5, 1.0, 0.0])
    assert np.allclose(c[6], [0.5, 3.0, 1.0])
    assert np.allclose(c[:4, 2], 0.0) and np.allclose(c[4:, 2], 1.0)


def test_yaw_rotation_of_many_yaws_is_each_rotation():
    yaws = np.random.default_rng(2).uniform(-4.0, 4.0, (3, 5))
    R = yaw_rotation(yaws)
    assert R.shape == (3, 5, 3, 3) and yaw_rotation(0.3).shape == (3, 3)
    np.testing.assert_array_equal(R[1, 2], yaw_rotation(yaws[1, 2]))
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-15)
    np.testing.assert_allclose(R[..., :, 0], np.stack([np.cos(yaws), np.sin(yaws), 0 * yaws], -1))
    np.testing.assert_allclose(np.linalg.det(R), 1.0)


def test_ray_box_intervals_of_an_axis_aligned_and_a_turned_box():
    """From the origin along +x: a unit cube centred at x = 3 spans t ∈ [2.5, 3.5]; turned 45° about z
    its diagonal, half-width √2/2, lies along the ray."""
    t_in, t_out = ray_box_intervals(
        np.array([[3.0, 0, 0], [3.0, 0, 0]]), np.ones((2, 3)), np.array([0.0, np.pi / 4]), np.zeros(3),
        np.array([[1.0, 0, 0]]),
    )  # fmt: skip
    np.testing.assert_allclose(t_in[:, 0], [2.5, 3 - np.sqrt(0.5)])
    np.testing.assert_allclose(t_out[:, 0], [3.5, 3 + np.sqrt(0.5)])


def test_iou_closed_forms():
    a = (np.zeros(3), np.ones(3), 0.0)
    assert np.isclose(iou_3d(a, a), 1.0)
    shifted = (np.array([0.5, 0.0, 0.0]), np.ones(3), 0.0)
    assert np.isclose(iou_3d(a, shifted), 0.5 / 1.5)
    # a unit cube and itself rotated 45° about z: octagon of area 2(√2 − 1)·... overlap = 2√2 − 2
    rotated = (np.zeros(3), np.ones(3), np.pi / 4)
    inter = 2 * np.sqrt(2) - 2
    assert np.isclose(iou_3d(a, rotated), inter / (2 - inter))
    assert iou_3d(a, (np.array([0.0, 0.0, 2.0]), np.ones(3), 0.0)) == 0.0


def test_iou_matches_monte_carlo():
    rng = np.random.default_rng(0)
    a = (np.array([0.2, -0.1, 0.4]), np.array([1.2, 0.6, 0.8]), 0.3)
    b = (np.array([0.5, 0.1, 0.6]), np.array([0.9, 0.9, 0.7]), -0.7)
    pts = rng.uniform(-1.5, 1.8, size=(400_000, 3))
    ina, inb = points_in_box(pts, *a), points_in_box(pts, *b)
    mc = (ina & inb).sum() / (ina | inb).sum()
    assert abs(iou_3d(a, b) - mc) < 0.01


def test_iou_matrix_skips_far_pairs_and_agrees_with_pairs():
    boxes = [(np.array([x, 0.0, 0.5]), np.ones(3), 0.1 * x) for x in (0.0, 0.4, 5.0)]
    m = iou_matrix(boxes, boxes)
    assert m.shape == (3, 3) and m[0, 2] == 0.0
    assert np.isclose(m[0, 1], iou_3d(boxes[0], boxes[1]))
