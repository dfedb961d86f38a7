"""Angle wrapping against an independent computation (the argument of e^{ia}) and at the ±π seam."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pipelines.core.angles import wrap_angle


@given(st.floats(-50.0, 50.0))
def test_wrap_angle_range_and_congruence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -np.pi < w <= np.pi
    k = (a - w) / (2 * np.pi)
    assert k == pytest.approx(round(k), abs=1e-9)


def test_wrap_angle_boundaries() -> None:
    np.testing.assert_allclose(
        wrap_angle([np.pi, -np.pi, 3 * np.pi, 0.0, -1e-300]), [np.pi, np.pi, np.pi, 0, 0]
    )


def test_wrap_angle_matches_the_argument_of_the_unit_complex_number() -> None:
    a = np.random.default_rng(0).uniform(-40.0, 40.0, 10_000)
    ref = np.angle(np.exp(1j * a))  # (−π, π] as well, computed through sin/cos instead of a modulo
    np.testing.assert_allclose(wrap_angle(a), ref, atol=1e-12)


def test_wrap_angle_keeps_the_seam_together() -> None:
    """Just above −π and just below +π are neighbours, whichever side of the seam a value starts on."""
    eps = 1e-9
    w = wrap_angle(np.array([-np.pi + eps, np.pi - eps, np.pi + eps, -np.pi - eps]))
    np.testing.assert_allclose(w, [-np.pi + eps, np.pi - eps, -np.pi + eps, np.pi - eps], atol=1e-12)
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)
