"""Wall thickness from two antiparallel faces."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.floorplan.fusion import WallFace
from pipelines.floorplan.thickness import face_thickness
from tests.unit.test_floorplan_patches import defaults


def face(fid: int, phi: float, d: float, s_range: tuple[float, float], sd: float = 0.01) -> WallFace:
    n = np.array([np.cos(phi), np.sin(phi)])
    anchor = n * d  # on the plane: its offset from the anchor is 0
    return WallFace(
        fid,
        anchor,
        np.array([np.pi / 2, phi, 0.0]),
        np.diag([1e-6, 1e-6, sd**2]),
        list(s_range),
        [0.0, 2.5],
        frames=10,
    )


def test_two_antiparallel_faces_give_the_thickness_and_its_std() -> None:
    # Wall centred on x = 1 with thickness 0.12: face A at x = 0.94 seen from −x, face B at x = 1.06 from +x.
    a = face(1, np.pi, -0.94, (-1.0, 1.0))
    b = face(2, 0.0, 1.06, (-0.8, 1.2))
    lone = face(3, np.pi / 2, 3.0, (-1.0, 1.0))
    th = face_thickness([a, b, lone], defaults())
    assert th[1].value == pytest.approx(0.12, abs=1e-6) and th[1].observed
    assert th[2].value == pytest.approx(0.12, abs=1e-6)
    assert th[1].std == pytest.approx(np.sqrt(2) * 0.01, rel=0.05)
    assert not th[3].observed and th[3].value == defaults()["default_thickness_m"]


def test_faces_facing_each_other_or_not_overlapping_do_not_pair() -> None:
    corridor = [face(1, 0.0, 1.0, (-1, 1)), face(2, np.pi, -2.0, (-1, 1))]  # 1 m apart, facing each other
    apart = [face(3, np.pi, -10.94, (-1, 1)), face(4, 0.0, 11.06, (3, 5))]
    th = face_thickness(corridor + apart, defaults())
    assert not any(t.observed for t in th.values())


def test_a_measurement_below_the_thinnest_wall_gives_the_truncated_posterior() -> None:
    # faces 2 cm apart with σ = 2 cm each: consistent with a wall ≥ 4 cm thick, estimated above 4 cm
    a = face(1, np.pi, -0.99, (-1.0, 1.0), sd=0.02)
    b = face(2, 0.0, 1.01, (-1.0, 1.0), sd=0.02)
    th = face_thickness([a, b], defaults())
    assert th[1].observed and defaults()["thickness_min_m"] < th[1].value < 0.08
    assert th[1].std < np.sqrt(2) * 0.02


def test_faces_placed_no_surer_than_the_prior_measure_no_thickness() -> None:
    # a 12 cm wall whose second face the poses left uncertain to ±15 cm: the pair's σ (15 cm) is wider than
    # the uniform prior's on [thickness_min_m, thickness_max_m], so it says nothing and the wall stays
    # unobserved (it had given a posterior median of ~0.2 m, flagged observed)
    config = defaults()
    prior = (config["thickness_max_m"] - config["thickness_min_m"]) / np.sqrt(12.0)
    a = face(1, np.pi, -0.94, (-1.0, 1.0))
    for sd, observed in ((0.5 * prior, True), (1.2 * prior, False)):
        th = face_thickness([a, face(2, 0.0, 1.06, (-1.0, 1.0), sd=sd)], config)
        assert th[1].observed is observed
