"""View planning: the finite-horizon DP against brute force, information gain, line of sight, paths,
and the place-visit metrics."""

from __future__ import annotations

import itertools

import numpy as np

from eval.places import first_visit_settling, policy_metrics, settle_index, visits
from pipelines.core.categorical import entropy
from pipelines.places.geometry import Places
from pipelines.places.path import headings, resample
from pipelines.places.planner import PanSpace, dp_values, information_gain

PAN = {"pan_range_deg": 60.0, "pan_bin_deg": 10.0, "pan_speed_deg_s": 20.0, "fov_deg": 58.0}


def test_dp_value_is_the_best_reachable_sequence() -> None:
    space = PanSpace(PAN, step_s=0.5)  # 7 angles, one bin per step
    assert len(space.angles) == 7 and space.max_move == 1
    R = np.random.default_rng(3).uniform(0, 1, (4, 7))
    V = dp_values(R, space, 0.8)
    for a0 in range(7):
        best = 0.0
        for seq in itertools.product(range(7), repeat=4):
            if abs(seq[0] - a0) > 0 or any(abs(x - y) > 1 for x, y in itertools.pairwise(seq)):
                continue
            best = max(best, sum(0.8**k * R[k, s] for k, s in enumerate(seq)))
        assert np.isclose(V[0, a0], best)


def test_information_gain_closed_form_and_bounds() -> None:
    P = np.array([[0.9, 0.1], [0.1, 0.9]])  # two labels, two categories
    b = np.array([[0.5, 0.5], [1.0, 0.0], [0.8, 0.2]])
    g = information_gain(b, P, unusual=0.0)
    # uniform belief: each label is seen with probability 1/2 and leaves a (0.9, 0.1) posterior
    assert np.isclose(g[0], np.log(2) - entropy(np.array([0.9, 0.1])))
    assert abs(g[1]) < 1e-9  # nothing left to learn
    assert 0 < g[2] < g[0]
    assert np.all(information_gain(b, P, 0.5) <= g + 1e-12)  # a less telling object tells less


def test_places_locate_prefers_the_smaller_nested_place() -> None:
    big = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    corner = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    places = Places((1, 2), (big, corner), (None, None))
    np.testing.assert_array_equal(places.locate(np.array([[0.5, 0.5], [3, 3], [5, 5]])), [1, 0, -1])


def test_resampled_path_heads_along_travel_and_keeps_it_when_standing() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    xy = np.array([[0, 0], [1, 0], [1, 0], [1, 1]], float)
    path = resample(t, xy, 0.5)
    assert len(path) == 7 and np.isclose(path.distance[-1], 2.0)
    np.testing.assert_allclose(path.yaw[:2], 0.0)
    np.testing.assert_allclose(path.yaw[-2], np.pi / 2)
    np.testing.assert_allclose(headings(np.array([[0, 0], [0, 0], [0, 1.0]])), np.pi / 2)


def test_visit_metrics_on_a_hand_made_trace() -> None:
    assert visits(np.array([0, 0, -1, 1, 1, 0])) == [(0, 2), (3, 5), (5, 6)]
    assert settle_index(np.array([True, False, True, True])) == 2
    assert settle_index(np.array([True, False])) is None
    t = np.arange(8) * 0.5
    place = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    pred_all = np.array([[-1, -1], [2, -1], [1, -1], [1, 0], [1, 0], [1, 3], [1, 3], [1, 3]])
    trace = {
        "t": t, "distance": t * 0.4, "place": place, "true": np.where(place == 0, 1, 3),
        "pred": pred_all[np.arange(8), place], "pred_all": pred_all, "place_true": np.array([1, 3]),
    }  # fmt: skip
    # place 0: right from step 2 (1.0 s after entering); place 1: from step 5, 0.5 s after entering at 4
    np.testing.assert_allclose(first_visit_settling(trace), [(1.0, 0.4), (0.5, 0.2)])
    m = policy_metrics(trace)
    assert m["final_accuracy"] == 1.0 and np.isclose(m["mean_accuracy"], 5 / 8)
    assert np.isclose(m["time_to_correct_s"], 0.75) and m["never_correct"] == 0.0
