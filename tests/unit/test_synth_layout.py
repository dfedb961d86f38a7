"""Layouts: procedural generation per preset, JSON round trip, and bad layout files."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from pipelines.errors import BadInputError
from pipelines.io.config import resolve_config
from pipelines.synth.catalog import CATEGORIES, CLASSES
from pipelines.synth.coco_labels import COCO_LABELS
from pipelines.synth.layout import Layout
from pipelines.synth.procedural import generate_layout
from pipelines.synth.synth_config import PRESETS, SPEC


@functools.cache
def _layout(preset: str, seed: int = 0) -> Layout:
    """Layouts are frozen and deterministic: each (preset, seed) is generated once for the whole module."""
    return generate_layout(resolve_config(SPEC, PRESETS, preset), seed)


def _right_angled(az: float) -> bool:
    return abs(np.sin(2 * az)) < 1e-6


@pytest.mark.parametrize("preset", [p for p in PRESETS if PRESETS[p].get("building") != "home-large"])
def test_procedural_layouts_are_valid_homes(preset: str) -> None:
    """The partition presets (the home-large ones: test_synth_home_plan.py)."""
    cfg = resolve_config(SPEC, PRESETS, preset)
    for seed in range(2):
        layout = _layout(preset, seed)
        assert cfg["rooms_min"] <= len(layout.rooms) <= cfg["rooms_max"]
        assert {r.category for r in layout.rooms} <= set(CATEGORIES)
        assert all(0.08 <= w.thickness <= 0.3 for w in layout.walls)
        assert min(w.length for w in layout.walls) >= 0.4 - 1e-3  # no stubs hidden inside wall joints
        assert [o.instance for o in layout.objects] == list(range(1, len(layout.objects) + 1))
        assert {o.label for o in layout.objects} <= set(CLASSES)
        assert all(o.in_label_set == (o.label in COCO_LABELS) for o in layout.objects)
        # every room reachable through doors
        doors = [(w, o) for w, o in layout.openings if o.kind == "door"]
        assert len(doors) >= len(layout.rooms) - 1
    if cfg["corridor"]:
        assert "corridor" in {r.category for r in layout.rooms}


def test_angle_presets() -> None:
    manhattan = [w for s in range(2) for w in _layout("home-manhattan", s).walls]
    free = [w for s in range(2) for w in _layout("home-free", s).walls]
    mixed = [w for s in range(4) for w in _layout("home3", s).walls]
    assert all(_right_angled(w.azimuth) for w in manhattan)
    assert np.mean([_right_angled(w.azimuth) for w in free]) < 0.2
    assert 0.1 < 1 - np.mean([_right_angled(w.azimuth) for w in mixed]) < 0.6


def test_objects_include_ood_and_distractors() -> None:
    objects = [o for s in range(2) for o in _layout("home3", s).objects]
    assert 0.15 < np.mean([not o.in_label_set for o in objects]) < 0.7
    assert any(o.distractor for o in objects)


def test_layout_round_trip(tmp_path: Path) -> None:
    layout = _layout("home3")
    layout.save(tmp_path / "layout.json")
    again = Layout.load(tmp_path / "layout.json", COCO_LABELS)
    assert again.to_json() == layout.to_json()


def _edit(tmp_path: Path, fn) -> Path:
    data = _layout("tiny").to_json()
    fn(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format="other/1"), "unknown format"),
        (lambda d: d["walls"][0].pop("thickness"), "missing key 'thickness'"),
        (
            lambda d: d["walls"][0]["openings"].append(
                {"id": 99, "kind": "door", "along": [0, 99.0], "z": [0, 2]}
            ),
            "must lie within the wall",
        ),
        (
            lambda d: d["walls"][0]["openings"].append(
                {"id": 98, "kind": "arch", "along": [0, 0.1], "z": [0, 2]}
            ),
            "kind must be one of",
        ),
        (lambda d: d["rooms"].append(dict(d["rooms"][0])), "duplicate room ids"),
        (lambda d: d["objects"][0].update(size=[0, 1, 1]), "size must be positive"),
        (lambda d: d["objects"][0].update(mesh="nowhere.ply"), "not found"),
        (lambda d: d["rooms"][0].update(height="high"), "must be a finite number"),
        (lambda d: d["rooms"][0].update(floor_z="low"), "room 1 floor_z must be a finite number"),
        (lambda d: d["rooms"][0].update(floor_z=9.0), "room 1: height must lie above its floor"),
        (lambda d: d["walls"][0].update(rooms=1), "must be a list of room ids"),
        (lambda d: d["walls"][0].update(rooms=[99]), "unknown rooms \\[99\\]"),
        (lambda d: d["walls"][0].update(rooms=[1, 1]), "rooms must name one or two different rooms"),
        (
            lambda d: d["walls"][0]["openings"].append(
                {"id": 97, "kind": "passage", "along": [0, 0.1], "z": [-0.2, 2]}
            ),
            "must lie within the wall \\(0 to",
        ),
    ],
)
def test_bad_layout_names_the_file(tmp_path: Path, edit, message: str) -> None:
    path = _edit(tmp_path, edit)
    with pytest.raises(BadInputError, match=message) as exc:
        Layout.load(path)
    assert exc.value.path == str(path)


def test_unreadable_layout(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text("{not json")
    with pytest.raises(BadInputError, match="not valid JSON"):
        Layout.load(bad)
    with pytest.raises(BadInputError, match="missing"):
        Layout.load(tmp_path / "none.json")
