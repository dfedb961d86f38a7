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
    n = np.array([-1.0, -1.0]) / np.sqrt(2.0)
    d = float(n @ [3.8, 1.8])  # a patch straddling the corner (4, 2), from (3.6, 2.0) to (4.0, 1.6)
    u = np.array([-n[1], n[0]])
    s = sorted(float((p - n * d) @ u) for p in (np.array([3.6, 2.0]), np.array([4.0, 1.6])))
    chord = replace(face(12, float(np.arctan2(n[1], n[0])), d, tuple(s)), **two)
    beside = replace(face(13, -np.pi / 2, -1.9, (0.1, 3.9)), **two)  # 10 cm in front of the back wall
    glimpses = [side, furniture, chord, beside]
    assert all(is_glimpse(g, config) for g in glimpses)
    assert [f.id for f in bounded_glimpses(walls, glimpses, config)] == [10]
