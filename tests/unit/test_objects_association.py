"""Association (boxes/association.py) and duplicate merging (boxes/merging.py)."""

from __future__ import annotations

import numpy as np

from pipelines.io.config import resolve_config
from pipelines.objects.boxes.association import associate
from pipelines.objects.boxes.boxes_config import CONFIG, PRESETS
from pipelines.objects.boxes.faces import corners_from_faces
from pipelines.objects.boxes.fusion import new_object
from pipelines.objects.boxes.merging import merge_duplicates
from pipelines.objects.boxes.observation import Observation

K1 = 20  # entries of the class distributions
CUP, CHAIR = np.full(K1, 0.03 / (K1 - 1)), np.full(K1, 0.03 / (K1 - 1))
CUP[0] = CHAIR[-1] = 0.97


def config(preset: str = "ltc") -> dict:
    return resolve_config(CONFIG, PRESETS, preset)


def obs(centre, size, probs=CUP, faces=(1, 1, 1, 1, 1, 1), yaw=0.0, sigma=0.02) -> Observation:
    flags = corners_from_faces(np.array(faces, bool))
    return Observation(0, np.asarray(probs, float), 0.9, np.asarray(centre, float), np.asarray(size, float),
                       yaw, flags, sigma, 500)  # fmt: skip


def objects(*observations: Observation, preset: str = "ltc") -> list:
    return [new_object(i + 1, o, 0, 1, config(preset)) for i, o in enumerate(observations)]


def test_two_cups_are_told_apart_and_each_finds_its_own() -> None:
    cups = objects(obs([0, 0, 0.8], [0.08] * 3), obs([0.25, 0, 0.8], [0.08] * 3))
    views = [obs([0.27, 0.01, 0.8], [0.08] * 3), obs([0.02, 0.0, 0.8], [0.08] * 3)]
    assert associate(views, cups, config()) == [(0, 1), (1, 0)]
    # a third cup 25 cm from the mapped ones is a new object, not one of them
    assert associate([obs([0.5, 0.0, 0.8], [0.08] * 3)], cups, config()) == []


def test_the_corner_gate_depends_on_the_class_and_the_pose() -> None:
    chair = objects(obs([0, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR))
    near = obs([0.3, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)
    assert associate([near], chair, config()) == [(0, 0)]
    other = obs([0.3, 0, 0.45], [0.5, 0.5, 0.9], probs=CUP)  # the same place, another class
    assert associate([other], chair, config()) == []
    far = obs([0.6, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)
    assert associate([far], chair, config()) == []
    lost = obs([0.6, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR, sigma=0.2)  # under a poor pose
    assert associate([lost], chair, config()) == [(0, 0)]


def test_a_partial_view_inside_a_mapped_object_joins_it() -> None:
    table = objects(obs([0, 0, 0.37], [1.4, 0.8, 0.75], probs=CHAIR))
    # only its left end seen, right side cut by the image border: no corner in common on the right
    part = obs([-0.45, 0, 0.37], [0.5, 0.8, 0.75], probs=CHAIR, faces=(1, 0, 1, 1, 1, 1))
    assert associate([part], table, config()) == [(0, 0)]


def test_the_naive_baseline_needs_iou() -> None:
    mapped = objects(obs([0, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR), preset="naive")
    assert associate([obs([0.1, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)], mapped, config("naive")) == [(0, 0)]
    assert associate([obs([0.4, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)], mapped, config("naive")) == []


def test_complementary_halves_merge_and_neighbours_do_not() -> None:
    cfg = config()
    # a couch seen as two halves, each cut on the side facing the other
    left = obs([-0.5, 0, 0.4], [0.95, 0.8, 0.8], probs=CHAIR, faces=(1, 0, 1, 1, 1, 1))
    right = obs([0.52, 0, 0.4], [0.95, 0.8, 0.8], probs=CHAIR, faces=(0, 1, 1, 1, 1, 1))
    mapped = {o.instance: o for o in objects(left, right)}
    assert merge_duplicates(mapped, cfg) == 1
    (couch,) = mapped.values()
    assert couch.instance == 1 and couch.size[0] > 1.9 and couch.merged == [2]
    # two chairs side by side, each fully observed: kept apart
    a = obs([-0.3, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)
    b = obs([0.3, 0, 0.45], [0.5, 0.5, 0.9], probs=CHAIR)
    mapped = {o.instance: o for o in objects(a, b)}
    assert merge_duplicates(mapped, cfg) == 0 and len(mapped) == 2


def test_duplicates_merge_only_with_compatible_classes() -> None:
    cfg = config()
    same = {o.instance: o for o in objects(obs([0, 0, 0.8], [0.1] * 3), obs([0.02, 0, 0.8], [0.09] * 3))}
    assert merge_duplicates(same, cfg) == 1
    other = {
        o.instance: o for o in objects(obs([0, 0, 0.8], [0.1] * 3), obs([0.02, 0, 0.8], [0.09] * 3, CHAIR))
    }
    assert merge_duplicates(other, cfg) == 0
