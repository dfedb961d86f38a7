"""Which mapped objects a frame should detect (boxes/nondetection.py), on ray-cast scenes."""

from __future__ import annotations

import numpy as np

from pipelines.core.boxes3d import box_corners
from pipelines.io.config import resolve_config
from pipelines.objects.boxes.boxes_config import CONFIG, PRESETS
from pipelines.objects.boxes.faces import corners_from_faces
from pipelines.objects.boxes.fusion import new_object
from pipelines.objects.boxes.nondetection import boxes_corners, expected, seen_by_any
from pipelines.objects.boxes.observation import Observation
from tests.unit.objects_scene import CAMERA, look_at, render, view_of

CFG = resolve_config(CONFIG, PRESETS, "ltc")
BOX = (np.array([3.0, 0.0, 0.4]), np.array([0.6, 0.5, 0.8]), 0.3)


def mapped(box) -> object:
    flags = corners_from_faces(np.ones(6, bool))
    o = Observation(0, np.array([0.9, 0.1]), 0.9, box[0], box[1], box[2], flags, 0.0, 500)
    return new_object(1, o, 0, 1, CFG)


def test_boxes_corners_matches_box_corners() -> None:
    objs = [mapped(BOX), mapped((np.array([1.0, 2.0, 0.3]), np.array([0.2, 0.4, 0.6]), -1.1))]
    for o, c in zip(objs, boxes_corners(objs), strict=True):
        assert np.allclose(c, box_corners(*o.box))


def test_an_object_in_plain_view_is_expected_and_one_that_left_too() -> None:
    T = look_at(np.array([0.5, -0.5, 1.1]), BOX[0])
    depth, _ = render(T, [BOX])
    exp, _ = expected([mapped(BOX)], view_of(T, depth), CFG)
    assert exp.tolist() == [True]
    empty, _ = render(T, [])  # the object moved away: the floor and nothing else behind its box
    exp, _ = expected([mapped(BOX)], view_of(T, empty), CFG)
    assert exp.tolist() == [True]


def test_hidden_tiny_far_or_behind_objects_are_not_expected() -> None:
    T = look_at(np.array([0.5, -0.5, 1.1]), BOX[0])
    wall = (np.array([1.8, -0.25, 1.0]), np.array([0.1, 3.0, 2.0]), 0.3)  # between camera and object
    depth, _ = render(T, [BOX, wall])
    assert not expected([mapped(BOX)], view_of(T, depth), CFG)[0][0]
    depth, _ = render(T, [BOX])
    tiny = (BOX[0], np.array([0.02, 0.02, 0.02]), 0.0)
    far = (BOX[0] + np.array([6.0, 0.0, 0.0]), BOX[1], 0.0)
    behind = (np.array([-2.0, -1.0, 0.4]), BOX[1], 0.0)
    exp, _ = expected([mapped(b) for b in (tiny, far, behind)], view_of(T, depth), CFG)
    assert not exp.any()


def test_seen_by_any_detection() -> None:
    rects = np.array([[10.0, 10.0, 50.0, 50.0], [100.0, 10.0, 140.0, 60.0]])
    boxes = np.array([[12.0, 12.0, 48.0, 52.0], [108.0, 20.0, 132.0, 44.0], [0.0, 0.0, 5.0, 5.0]])
    assert seen_by_any(rects, boxes, 0.3).tolist() == [True, True]  # IoU; a part inside covering ¼
    assert seen_by_any(rects, boxes[2:], 0.3).tolist() == [False, False]
    assert seen_by_any(rects, np.zeros((0, 4)), 0.3).tolist() == [False, False]
    # only detections of a compatible class count when a compatibility matrix is given
    compatible = np.zeros((2, len(boxes)), bool)
    assert seen_by_any(rects, boxes, 0.3, compatible).tolist() == [False, False]
    compatible[0] = True
    assert seen_by_any(rects, boxes, 0.3, compatible).tolist() == [True, False]


def test_the_floor_is_the_lowest_level_seen_in_quantity() -> None:
    from pipelines.objects.floor import FloorEstimate, sampled

    floor = FloorEstimate()
    table = (np.array([3.0, 0.0, 0.36]), np.array([2.0, 3.0, 0.72]), 0.0)  # a table top hides most floor
    for x in (1.2, 1.4, 1.6):
        T = look_at(np.array([x, 0.0, 1.6]), np.array([2.8, 0.0, 0.5]))
        depth, _ = render(T, [table])
        floor.add(depth, T, sampled(CAMERA.rays()).reshape(-1, 3))
    assert abs(np.argmax(floor.hist) * 0.02 - 10.0 - 0.72) < 0.03  # the most samples: the table top
    assert floor.height is not None and abs(floor.height) < 0.03


def test_the_floor_stays_when_a_table_top_outgrows_it() -> None:
    """The 7-Scenes kitchen's case: the floor seen in the first frames, then hundreds of frames of the
    table top alone; the floor must not jump up to the table (its points would be removed as floor)."""
    from pipelines.objects.floor import FloorEstimate, sampled

    floor = FloorEstimate()
    rays = sampled(CAMERA.rays()).reshape(-1, 3)
    table = (np.array([3.0, 0.0, 0.36]), np.array([2.0, 3.0, 0.72]), 0.0)
    for x in (1.0, 1.2, 1.4, 1.6, 1.8):  # the floor in view in front of the table
        T = look_at(np.array([x, 0.0, 1.6]), np.array([2.8, 0.0, 0.5]))
        floor.add(render(T, [table])[0], T, rays)
    assert floor.height is not None and abs(floor.height) < 0.03
    T = look_at(np.array([2.2, 0.0, 1.6]), np.array([3.0, 0.0, 0.72]))  # only the table top in view
    depth, _ = render(T, [table])
    for _ in range(40):
        floor.add(depth, T, rays)
    level = lambda z: floor.hist[int((z + 10.0) / 0.02) - 2 :][:5].sum()  # noqa: E731
    assert level(0.72) > 5 * level(0.0)  # the table top now outnumbers the floor, as in the kitchen
    assert abs(floor.height) < 0.03, floor.height
