"""A detection seen in 3D (pipelines/objects/boxes/observation.py) on ray-cast boxes (objects_scene)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipelines.core.boxes3d import iou_3d
from pipelines.io.config import resolve_config
from pipelines.objects.boxes.boxes_config import CONFIG, PRESETS
from pipelines.objects.boxes.faces import FACE_CORNERS, quarter_turn, turns_towards
from pipelines.objects.boxes.observation import face_normals, observe
from pipelines.objects.boxes.points import mask_points, object_part
from tests.unit.objects_scene import look_at, mask_box, render, view_of

BOX = (np.array([3.0, 0.0, 0.4]), np.array([0.6, 0.5, 0.8]), 0.3)
PROBS = np.array([0.8, 0.1, 0.1])


def config(preset: str = "ltc", **sets) -> dict:
    return resolve_config(CONFIG, PRESETS, preset, None, [f"{k}={v}" for k, v in sets.items()])


def seen(eye, boxes=(BOX,), mask_of: int = 0, floor: float | None = 0.0, mask=None, cfg=None):
    T = look_at(np.asarray(eye, float), boxes[0][0])
    depth, masks = render(T, list(boxes))
    m = masks[mask_of] if mask is None else mask
    return observe(view_of(T, depth), 0, mask_box(m), m, PROBS, 0.9, floor, cfg or config()), masks


def faces_in_box_numbering(obs) -> np.ndarray:
    """The observation's corner flags renumbered to BOX's yaw."""
    k = turns_towards(obs.yaw, BOX[2])
    return quarter_turn(obs.size, obs.yaw, obs.corners_observed, np.zeros(6), k)[2]


def test_an_oblique_view_gives_the_box() -> None:
    obs, _ = seen([1.0, -1.5, 1.1])
    assert abs(((obs.yaw - BOX[2] + np.pi / 4) % (np.pi / 2)) - np.pi / 4) < np.radians(2)
    assert iou_3d((obs.centre, obs.size, obs.yaw), BOX) > 0.7
    assert obs.corners_observed.sum() >= 6  # all but the hidden ones at the back


def test_a_frontal_view_leaves_the_far_face_unobserved() -> None:
    # looking along the box's x axis from the height of its top: only the front face has depth
    c, _, yaw = BOX
    eye = c - 2.5 * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    eye[2] = 0.8
    obs, _ = seen(eye)
    flags = faces_in_box_numbering(obs)
    assert not flags[FACE_CORNERS[1]].any()  # x+, the far face
    assert flags[[0, 3]].all()  # front bottom corners: the object ends there (on the floor)
    assert obs.size.min() < 0.2  # only the front face was measured: the box is thin


def test_the_image_border_cuts_the_faces_beyond_it() -> None:
    # turned so that the box runs off the left edge of the image
    T = look_at(np.array([1.2, 0.0, 1.0]), BOX[0] + np.array([0.0, -0.9, 0.0]))
    depth, masks = render(T, [BOX])
    view = view_of(T, depth)
    got = mask_points(view, mask_box(masks[0]), masks[0], 0.0, config())
    assert got.cut_sides.tolist() == [True, False, False, False]
    obs = observe(view, 0, mask_box(masks[0]), masks[0], PROBS, 0.9, 0.0, config())
    facing_left = face_normals(obs.yaw) @ -T[:3, 0] > 0.25
    assert facing_left.any() and not obs.corners_observed[FACE_CORNERS[facing_left].ravel()].any()
    assert obs.corners_observed.any()


def test_an_occluder_hides_the_corners_behind_it() -> None:
    front = (np.array([2.0, 0.0, 0.2]), np.array([0.3, 1.2, 0.4]), 0.0)  # a low wall before BOX
    T = look_at(np.array([0.5, 0.0, 0.8]), BOX[0])
    depth, masks = render(T, [BOX, front])
    obs = observe(view_of(T, depth), 0, mask_box(masks[0]), masks[0], PROBS, 0.9, 0.0, config())
    assert not obs.corners_observed[:4].any()  # bottom corners: behind the low wall
    assert obs.corners_observed[4:].any()


def test_mask_bleed_onto_the_wall_behind_and_the_floor_is_dropped() -> None:
    wall = (np.array([3.6, 0.0, 1.0]), np.array([0.1, 4.0, 2.0]), 0.0)  # 0.3 m behind BOX's back
    box = (BOX[0], BOX[1], 0.0)
    T = look_at(np.array([1.0, -0.8, 1.1]), box[0])
    depth, masks = render(T, [box, wall])
    bled = cv2.dilate(masks[0], np.ones((9, 9), np.uint8))  # 4 px beyond the object all round
    obs = observe(view_of(T, depth), 0, mask_box(bled), bled, PROBS, 0.9, 0.0, config())
    assert obs.size[0] < 0.7 and obs.size[1] < 0.6  # not stretched to the wall or along the floor
    assert obs.centre[2] - obs.size[2] / 2 == pytest.approx(0.0, abs=1e-9)  # resting on the floor
    assert iou_3d((obs.centre, obs.size, obs.yaw), box) > 0.6


def test_naive_observations_have_every_corner_observed() -> None:
    obs, _ = seen([1.0, -1.5, 1.1], cfg=config("naive"))
    assert obs.corners_observed.all()


def test_too_little_depth_gives_no_observation() -> None:
    T = look_at(np.array([1.0, -1.5, 1.1]), BOX[0])
    depth, masks = render(T, [BOX])
    depth[:] = 0.0
    assert observe(view_of(T, depth), 0, mask_box(masks[0]), masks[0], PROBS, 0.9, 0.0, config()) is None


def test_the_object_part_is_the_depth_continuous_one_holding_the_core() -> None:
    d = np.full((20, 20), 2.0)
    d[:, 14:] = 2.6  # a wall 0.6 m behind, right of the object
    d[15:, :6] = 1.2  # an occluder in front, bottom left
    ok = np.ones_like(d, bool)
    core = np.zeros_like(d, bool)
    core[5:12, 5:12] = True
    part = object_part(d, ok, core, 0.12)
    assert part[:14, :14].all() and part[14, 6:14].all()  # the object's samples next to the occluder
    assert not part[:, 14:].any() and not part[14:, :6].any()  # are the far ones of a jump: they leave
    assert object_part(d, ok, np.zeros_like(core), 0.12).sum() == part.sum()  # the largest: the same
