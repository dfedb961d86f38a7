"""The second session: a share of a layout's objects moved, removed or added, all of them placed validly.

Geometry is checked with independent code here (ray casting, separating axes), not the module's cv2 tests.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from pipelines.io.config import resolve_config
from pipelines.synth.coco_labels import COCO_LABELS
from pipelines.synth.layout import Layout, SceneObject, layout_problem
from pipelines.synth.procedural import generate_layout
from pipelines.synth.sessions import CHANGE_SHARES, MIN_MOVE_M, change_objects
from pipelines.synth.synth_config import PRESETS, SPEC


def _layout(preset: str, seed: int) -> Layout:
    return generate_layout(resolve_config(SPEC, PRESETS, preset), seed)


def _corners(o: SceneObject) -> np.ndarray:
    c, s = np.cos(o.yaw), np.sin(o.yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.asarray(o.size[:2]) / 2
    return np.asarray(o.centre[:2]) + local @ np.array([[c, -s], [s, c]]).T


def _inside(poly: np.ndarray, p: np.ndarray) -> bool:
    """Ray casting along +x."""
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = (a[:, 1] > p[1]) != (b[:, 1] > p[1])
    x = a[:, 0] + (p[1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / np.where(crosses, b[:, 1] - a[:, 1], 1.0)
    return bool((crosses & (x > p[0])).sum() % 2)


def _overlap(p: np.ndarray, q: np.ndarray, tol: float = 1e-4) -> bool:
    """Separating axis theorem for two convex quadrilaterals (touching is not overlapping)."""
    for poly in (p, q):
        edges = np.roll(poly, -1, axis=0) - poly
        for n in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
            a, b = p @ n, q @ n
            if a.max() <= b.min() + tol * np.linalg.norm(n) or b.max() <= a.min() + tol * np.linalg.norm(n):
                return False
    return True


def _z(o: SceneObject) -> tuple[float, float]:
    return o.centre[2] - o.size[2] / 2, o.centre[2] + o.size[2] / 2


def _rests_on(top: SceneObject, below: SceneObject) -> bool:
    return abs(_z(top)[0] - _z(below)[1]) < 0.02 and _inside(_corners(below), np.asarray(top.centre[:2]))


@pytest.mark.parametrize(
    ("preset", "seed", "fraction"), [("home3", 0, 0.3), ("home3", 1, 0.5), ("office8", 2, 0.2)]
)
def test_changes_have_the_right_number_and_kinds_and_valid_poses(
    preset: str, seed: int, fraction: float
) -> None:
    before = _layout(preset, seed)
    after, changes = change_objects(before, fraction, seed)
    assert layout_problem(after) is None
    n = round(fraction * len(before.objects))
    kinds = Counter(c["change"] for c in changes)
    assert len(changes) == n
    assert kinds["moved"] == round(n * CHANGE_SHARES["moved"])
    assert kinds["removed"] == round(n * CHANGE_SHARES["removed"])
    old, new = {o.instance: o for o in before.objects}, {o.instance: o for o in after.objects}
    assert len({c["instance"] for c in changes}) == n, "one change per object"
    rooms = {r.id: np.asarray(r.polygon) for r in after.rooms}
    for c in changes:
        i = c["instance"]
        if c["change"] == "removed":
            assert i in old and i not in new and c["new_centre"] is None
            continue
        o = new[i]
        assert list(o.centre) == c["new_centre"] and o.room == c["new_room"]
        assert all(_inside(rooms[o.room], p) for p in _corners(o)), f"{o.label} leaves room {o.room}"
        for other in after.objects:
            if other.instance == i or _rests_on(o, other) or _rests_on(other, o):
                continue
            z_overlap = _z(other)[0] < _z(o)[1] - 1e-6 and _z(o)[0] < _z(other)[1] - 1e-6
            assert not (z_overlap and _overlap(_corners(o), _corners(other))), (o.label, other.label)
        if c["change"] == "moved":
            assert (old[i].label, old[i].size, old[i].in_label_set) == (o.label, o.size, o.in_label_set)
            assert np.linalg.norm(np.subtract(o.centre, old[i].centre)) >= MIN_MOVE_M
            assert c["old_centre"] == list(old[i].centre)
        else:
            assert i not in old and i > max(old) and c["old_centre"] is None
            assert o.in_label_set == (o.label in COCO_LABELS)
    changed = {c["instance"] for c in changes}
    assert all(new[i] == old[i] for i in old if i not in changed), "the other objects stay as they were"
    for i in new:  # nothing left floating: what stood on something still does
        if i in old and i not in changed and _z(new[i])[0] > 0.05:
            was_on = [o.instance for o in before.objects if _rests_on(old[i], o)]
            assert all(j in new and _rests_on(new[i], new[j]) for j in was_on)


def test_changes_are_deterministic_in_the_seed() -> None:
    layout = _layout("home3", 3)
    a = change_objects(layout, 0.4, seed=7)
    assert change_objects(layout, 0.4, seed=7) == a
    assert change_objects(layout, 0.4, seed=8) != a


def test_no_change_and_bad_fraction() -> None:
    layout = _layout("tiny", 0)
    same, changes = change_objects(layout, 0.0, seed=1)
    assert changes == [] and same.objects == layout.objects
    with pytest.raises(ValueError, match="fraction"):
        change_objects(layout, 1.5, seed=1)
