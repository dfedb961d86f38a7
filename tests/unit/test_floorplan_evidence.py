"""Which fused faces are walls: their own evidence, and glimpses the walls around them vouch for."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipelines.floorplan.fusion import has_wall_evidence, is_glimpse
from pipelines.floorplan.refine import bounded_glimpses
from tests.unit.test_floorplan_patches import defaults
from tests.unit.test_floorplan_thickness import face


def test_evidence_is_area_and_placement_not_the_frame_count() -> None:
    config = defaults()
    wall = face(1, 0.0, 1.0, (0.0, 2.0))  # 2 m × 2.5 m, 10 frames, σ 1 cm
    assert has_wall_evidence(wall, config) and not is_glimpse(wall, config)
    strip = replace(wall, z_range=[1.0, 1.1], s_range=[0.0, 1.0], frames=40)  # a shelf edge, 0.1 m²
    assert not has_wall_evidence(strip, config) and not is_glimpse(strip, config)
    unsure = replace(wall, local_cov=np.diag([1e-6, 1e-6, 0.2**2]))  # placed to ±20 cm
    assert not has_wall_evidence(unsure, config)
    glimpse = replace(wall, frames=2)
    assert not has_wall_evidence(glimpse, config) and is_glimpse(glimpse, config)


def _segment_face(fid: int, p: tuple[float, float], q: tuple[float, float], inside: tuple[float, float]):
    """A glimpsed face (2 frames) on the segment p → q, its normal towards the point `inside`."""
    p_, q_ = np.asarray(p, float), np.asarray(q, float)
    v = (q_ - p_) / np.linalg.norm(q_ - p_)
    n = np.array([-v[1], v[0]])
    n = n if n @ (np.asarray(inside) - p_) > 0 else -n
    d = float(n @ p_)
    u = np.array([-n[1], n[0]])
    s = sorted(float((x - n * d) @ u) for x in (p_, q_))
    return replace(face(fid, float(np.arctan2(n[1], n[0])), d, tuple(s)), frames=2)


def test_a_glimpse_is_a_wall_when_it_spans_between_two_walls() -> None:
    config = defaults()
    # A 4 × 2 m room corner: back wall y = 2, closet front wall y = 1.2, left x = 0, right x = 4.
    walls = [
        face(1, -np.pi / 2, -2.0, (0.0, 4.0)),
        face(2, -np.pi / 2, -1.2, (0.0, 4.0)),
        face(3, 0.0, 0.0, (0.0, 2.0)),
        face(4, np.pi, -4.0, (-2.0, 0.0)),
    ]
    two = {"frames": 2}
    side = replace(face(10, 0.0, 1.0, (1.25, 1.95)), **two)  # closet side x = 1, back to front wall
    furniture = replace(face(11, 0.0, 3.0, (0.0, 0.5)), **two)  # free-standing, 0.7 m from any wall
    chord = _segment_face(12, (3.6, 2.0), (4.0, 1.6), (3.0, 1.0))  # a patch straddling the corner (4, 2)
    beside = replace(face(13, -np.pi / 2, -1.9, (0.1, 3.9)), **two)  # 10 cm in front of the back wall
    glimpses = [side, furniture, chord, beside]
    assert all(is_glimpse(g, config) for g in glimpses)
    assert [f.id for f in bounded_glimpses(walls, glimpses, config)] == [10]


def test_a_bay_seen_once_is_walls_when_its_glimpses_run_floor_to_ceiling() -> None:
    config = defaults()
    # The exterior wall y = 0 (room at y > 0) broken by a bay: sides (2, 0) → (2.5, −0.8) and
    # (4, 0) → (3.5, −0.8), front y = −0.8 from x = 2.5 to 3.5; the sides' lines meet at (3, −1.6), 0.8 m
    # behind the front's middle: farther than half its length plus corner_patch_margin_m, so no corner patch.
    walls = [face(1, np.pi / 2, 0.0, (-2.0, 0.0)), face(2, np.pi / 2, 0.0, (-6.0, -4.0))]
    bay = [
        _segment_face(10, (2.0, 0.0), (2.5, -0.8), (3.0, -0.4)),
        _segment_face(11, (2.5, -0.8), (3.5, -0.8), (3.0, -0.4)),
        _segment_face(12, (4.0, 0.0), (3.5, -0.8), (3.0, -0.4)),
    ]
    assert all(is_glimpse(g, config) for g in bay)
    levels = (0.0, 2.5)  # the faces' z range is 0 … 2.5: floor to ceiling
    assert [f.id for f in bounded_glimpses(walls, bay, config, levels)] == [10, 11, 12]
    # the same chain stopping 0.6 m below the ceiling (a wardrobe's sides and front): nothing vouches
    low = [replace(g, z_range=[0.0, 1.9]) for g in bay]
    assert bounded_glimpses(walls, low, config, levels) == []
    # without the floor and ceiling heights only glimpses ending on walls count
    assert bounded_glimpses(walls, bay, config) == []
