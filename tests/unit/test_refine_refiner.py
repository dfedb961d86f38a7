"""The per-frame refinement on a constructed sequence: a panning camera, one object, one false positive."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import invert_T, make_T, so3_exp, transform_points
from pipelines.detections.propagation import crop_mask
from pipelines.detections.refine_detections_config import CONFIG
from pipelines.detections.refiner import FrameInput, Refiner

CAM = PinholeCamera(320, 240, 262.5, 262.5, 159.5, 119.5)
W, H = CAM.width, CAM.height
CORNERS = np.array([[-0.2, -0.15, 2.0], [0.2, -0.15, 2.0], [0.2, 0.15, 2.0], [-0.2, 0.15, 2.0]])  # frame 0
CONFIDENT = np.array([0.1, 0.8, 0.1])  # over (chair, table, other)


def _pose(k: int) -> np.ndarray:
    """The camera turns 2° per frame about its y axis and moves 2 cm sideways."""
    return make_T(so3_exp([0.0, np.radians(2.0) * k, 0.0]), [0.02 * k, 0.0, 0.0])


def _object_box(k: int) -> np.ndarray:
    uv, _ = CAM.project(transform_points(invert_T(_pose(k)), CORNERS))
    return np.concatenate([uv.min(0), uv.max(0)]) + 0.5


def _frame(
    k: int, detected: bool, occluded: bool = False, fp: bool = False, depth: bool = True
) -> FrameInput:
    box = _object_box(k)
    x0, y0, x1, y1 = np.round(box).astype(int)
    d = np.full((H, W), 4.0, np.float32)
    obj_depth = transform_points(invert_T(_pose(k)), CORNERS)[:, 2].mean()
    d[y0:y1, x0:x1] = obj_depth
    if occluded:
        d[y0 - 5 : y1 + 5, x0 - 5 : x1 + 5] = 0.8  # something close in front of it
    mask = np.zeros((H, W), np.uint8)
    mask[y0:y1, x0:x1] = 255
    boxes, probs, scores, masks = [], [], [], []
    if detected:
        boxes.append(box), probs.append(CONFIDENT), scores.append(0.8), masks.append(crop_mask(mask, box))
    if fp:
        boxes.append(np.array([10.0, 10.0, 40.0, 40.0])), probs.append(np.array([0.7, 0.2, 0.1]))
        scores.append(0.9), masks.append(None)
    return FrameInput(
        k, _pose(k), d if depth else None, np.array(boxes).reshape(-1, 4), np.array(probs).reshape(-1, 3),
        np.array(scores, np.float32), masks,
    )  # fmt: skip


def _config(**kw) -> dict:
    return {**{k: p.default for k, p in CONFIG.items()}, **kw}


def test_a_missed_object_is_reproposed_where_it_projects_and_its_fp_is_not() -> None:
    r = Refiner(CAM, _config())
    outs = [r.step(_frame(k, detected=k < 3, fp=k == 1)) for k in range(4)]
    track = outs[0][0].track
    assert all(o.track == track for o in (outs[1][0], outs[2][0]))  # one object, one track
    assert outs[1][1].track != track  # the false positive starts its own track
    rep = outs[3]
    assert len(rep) == 1 and rep[0].source == -1 and rep[0].track == track  # FP (1 hit) not re-proposed
    np.testing.assert_allclose(rep[0].box, _object_box(3), atol=1.5)
    assert rep[0].score == pytest.approx(0.8 * CONFIG["decay"].default)
    np.testing.assert_allclose(rep[0].probs, outs[2][0].probs)  # belief kept, not updated
    x0, y0, x1, y1 = _object_box(3)
    assert rep[0].mask is not None and rep[0].mask.pixels.sum() > 0.9 * (x1 - x0) * (y1 - y0)


def test_the_filter_sharpens_the_class_along_the_track() -> None:
    r = Refiner(CAM, _config())
    probs = [r.step(_frame(k, detected=True))[0].probs for k in range(3)]
    assert probs[0][1] == pytest.approx(0.8)
    assert probs[1][1] > probs[0][1] and probs[2][1] > probs[1][1]


def test_an_occluded_object_fails_the_depth_check() -> None:
    r = Refiner(CAM, _config())
    for k in range(3):
        r.step(_frame(k, detected=True))
    assert r.step(_frame(3, detected=False, occluded=True)) == []
    assert r.counts["rejected_depth"] == 1


def test_without_depth_only_bounds_and_decay_apply() -> None:
    r = Refiner(CAM, _config())
    for k in range(3):
        r.step(_frame(k, detected=True, depth=False))
    assert len(r.step(_frame(3, detected=False, occluded=True, depth=False))) == 1  # nothing to check it
    assert r.counts["rotation_homographies"] > 0 and r.counts["plane_homographies"] == 0


def test_tracks_expire_after_max_misses_and_low_scores_are_not_output() -> None:
    r = Refiner(CAM, _config(max_misses=2, decay=0.5, min_score=0.3))
    for k in range(3):
        r.step(_frame(k, detected=True))
    assert len(r.step(_frame(3, detected=False))) == 1  # 0.8 · 0.5 = 0.4
    assert r.step(_frame(4, detected=False)) == []  # 0.8 · 0.25 = 0.2 < 0.3
    assert r.counts["rejected_score"] == 1
    r.step(_frame(5, detected=False))
    assert r.tracks == []


def test_a_box_leaving_the_image_is_not_reproposed() -> None:
    r = Refiner(CAM, _config())
    r.step(_frame(0, detected=True))
    r.step(_frame(1, detected=True))
    far = _frame(40, detected=False)  # 80° later the object is out of view
    assert r.step(far) == []
    assert r.counts["rejected_bounds"] == 1
