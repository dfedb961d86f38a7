"""Angles on the circle: one wrapping rule for every angle semmap compares or stores.

Plane azimuths (PPS φ), robot headings, bearings and pan angles are circular: +179° and −179° are 2°
apart. Wrap differences into (−π, π] with `wrap_angle` instead of comparing plain numbers; callers
that only use |wrapped| or a modulo bin do not depend on which end of the interval holds ±π.
"""

from __future__ import annotations

import numpy as np

_TWO_PI = 2.0 * np.pi


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into (−π, π] (−π maps to +π), congruent to `a` modulo 2π."""
    w = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), _TWO_PI)
    return np.where(w <= -np.pi, w + _TWO_PI, w)
