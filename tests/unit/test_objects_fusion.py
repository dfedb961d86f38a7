"""Fusion of observations into box objects (pipelines/objects/boxes/fusion.py): faces, class, existence."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.core.categorical import normalize
from pipelines.io.config import resolve_config
from pipelines.objects.boxes.boxes_config import CONFIG, PRESETS
from pipelines.objects.boxes.faces import corners_from_faces
from pipelines.objects.boxes.fusion import (
    detection_rate,
    fuse_observation,
    missed,
    new_object,
    observation_weight,
)
from pipelines.objects.boxes.observation import Observation

P = np.array([0.7, 0.2, 0.1])


def config(preset: str = "ltc", **sets) -> dict:
    return resolve_config(CONFIG, PRESETS, preset, None, [f"{k}={v}" for k, v in sets.items()])


def obs(centre, size, faces=(1, 1, 1, 1, 1, 1), yaw=0.0, probs=P, score=0.9, sigma=0.0) -> Observation:
    flags = corners_from_faces(np.array(faces, bool))
    return Observation(0, np.asarray(probs, float), score, np.asarray(centre, float), np.asarray(size, float),
                       yaw, flags, sigma, 500)  # fmt: skip


def test_observed_faces_are_averaged() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0.5], [1.0, 1.0, 1.0]), 0, 1, cfg)
    fuse_observation(o, obs([0, 0, 0.5], [1.2, 1.0, 1.0]), 1, 1, cfg)
    assert o.size[0] == pytest.approx(1.1)
    assert o.centre == pytest.approx([0, 0, 0.5])
    assert o.observations == 2 and o.corners_observed.all()


def test_a_view_offset_by_the_pose_moves_the_position_not_the_shape() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0.5], [1.0, 0.6, 1.0]), 0, 1, cfg)
    # the same object seen 0.2 m off under a pose known to 0.1 m, only its front (x−) face observed:
    # the shift comes from it, the unobserved back follows it instead of stretching the box
    view = obs([0.2, 0, 0.5], [1.0, 0.6, 1.0], faces=(1, 0, 1, 1, 1, 1), sigma=0.1)
    fuse_observation(o, view, 1, 1, cfg)
    w = observation_weight(view, cfg)
    assert o.size == pytest.approx([1.0, 0.6, 1.0])
    assert o.centre[0] == pytest.approx(0.2 * w / (1.0 + w))


def test_unobserved_faces_extend_observed_ones_replace() -> None:
    cfg = config()
    # seen from the front only: the back (x+) face is not observed, the box is thin
    o = new_object(1, obs([0.05, 0, 0.5], [0.1, 1.0, 1.0], faces=(1, 0, 1, 1, 1, 1)), 0, 1, cfg)
    assert not o.face_observed[1]
    # a partial view that reaches further back without seeing the end: extended, still unobserved
    fuse_observation(o, obs([0.2, 0, 0.5], [0.4, 1.0, 1.0], faces=(1, 0, 1, 1, 1, 1)), 1, 1, cfg)
    assert o.size[0] == pytest.approx(0.4) and not o.face_observed[1]
    # a view that sees the back: it replaces the lower bound
    fuse_observation(o, obs([0.3, 0, 0.5], [0.6, 1.0, 1.0]), 2, 1, cfg)
    assert o.size[0] == pytest.approx(0.6) and o.face_observed[1]
    # a later frontal view, thin again: its back face is unobserved and changes nothing
    fuse_observation(o, obs([0.05, 0, 0.5], [0.1, 1.0, 1.0], faces=(1, 0, 1, 1, 1, 1)), 3, 1, cfg)
    assert o.size[0] == pytest.approx(0.6)


def test_a_wrongly_flagged_partial_view_is_not_averaged_in() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0.5], [1.0, 1.0, 1.0]), 0, 1, cfg)
    # flags say everything was observed, but the view ends 0.5 m inside the object's x+ face
    fuse_observation(o, obs([-0.25, 0, 0.5], [0.5, 1.0, 1.0]), 1, 1, cfg)
    assert o.size[0] == pytest.approx(1.0)
    naive = config("naive")
    o = new_object(1, obs([0, 0, 0.5], [1.0, 1.0, 1.0]), 0, 1, naive)
    fuse_observation(o, obs([-0.25, 0, 0.5], [0.5, 1.0, 1.0]), 1, 1, naive)  # the baseline averages
    assert o.size[0] == pytest.approx(0.75)


def test_observations_of_another_yaw_numbering_are_renumbered() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0.5], [1.0, 0.4, 1.0], yaw=0.1), 0, 1, cfg)
    # the same box written a quarter turn on: sizes swapped
    fuse_observation(o, obs([0, 0, 0.5], [0.4, 1.0, 1.0], yaw=0.1 + np.pi / 2 - 0.2), 1, 1, cfg)
    assert o.size[:2] == pytest.approx([1.0, 0.4], abs=0.05)
    assert -0.01 < o.yaw < 0.11


def test_weights_follow_the_pose_uncertainty() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0.5], [1.0, 1.0, 1.0]), 0, 1, cfg)
    fuse_observation(o, obs([0, 0, 0.5], [2.0, 1.0, 1.0], sigma=0.5), 1, 1, cfg)  # a poorly localized view
    assert o.size[0] < 1.05


def test_class_fusion_dirichlet_and_bayes() -> None:
    for fusion in ("dirichlet", "bayes"):
        cfg = config(semantic_fusion=f'"{fusion}"')
        o = new_object(1, obs([0, 0, 0], [1, 1, 1], probs=[0.6, 0.3, 0.1]), 0, 1, cfg)
        for _ in range(5):
            fuse_observation(o, obs([0, 0, 0], [1, 1, 1], probs=[0.2, 0.7, 0.1]), 1, 1, cfg)
        assert o.label_index == 1 and o.probs.sum() == pytest.approx(1.0)
    cfg = config()
    o = new_object(1, obs([0, 0, 0], [1, 1, 1], probs=[0.6, 0.3, 0.1]), 0, 1, cfg)
    fuse_observation(o, obs([0, 0, 0], [1, 1, 1], probs=[0.2, 0.7, 0.1]), 1, 1, cfg)
    prior = cfg["dirichlet_prior"] / 3
    expected = normalize(np.array([0.6 + 0.2 + prior, 0.3 + 0.7 + prior, 0.2 + prior]))
    assert o.probs == pytest.approx(expected)  # Dirichlet: the prior plus the evidence


def test_existence_rises_with_detections_and_falls_with_misses() -> None:
    cfg = config()
    o = new_object(1, obs([0, 0, 0], [1, 1, 1]), 0, 1, cfg)
    first = o.score
    for f in range(1, 10):
        fuse_observation(o, obs([0, 0, 0], [1, 1, 1]), f, 1, cfg)
    assert o.score > first and o.score <= cfg["existence_max"] + 1e-9
    p = detection_rate(o, cfg)
    assert p == pytest.approx(cfg["detection_rate_range"][1])  # always seen: the clipped maximum
    n = 0
    while o.score >= cfg["remove_below"]:
        missed(o, 2, cfg)
        n += 1
    assert 2 <= n <= 6 and o.views == o.observations + n
    # an object the detector finds one view in four loses less per miss
    r = new_object(2, obs([0, 0, 0], [1, 1, 1]), 0, 1, cfg)
    for _ in range(9):
        missed(r, 1, cfg)
    drop = r.score
    missed(r, 1, cfg)
    assert np.log(r.score / (1 - r.score)) - np.log(drop / (1 - drop)) > np.log(0.2 / 0.95) - 1e-9
