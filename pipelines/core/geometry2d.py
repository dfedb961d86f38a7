"""Segments in the floor plane (x, y): cutting gaps out of a segment, and whether segments cross.

Used for line of sight past walls: a wall with door openings becomes its solid pieces, and a sight
line is blocked when it crosses one of them.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12
_ENDPOINT_T = 1e-6  # share of a sight line at each end that may touch a segment without crossing it


def subtract_intervals(start: np.ndarray, end: np.ndarray, gaps: list[tuple[float, float]]) -> np.ndarray:
    """The pieces (k, 2, 2) of segment start → end left after removing the `gaps` (distances along it,
    in any order, possibly overlapping or reaching past the ends); none for a zero-length segment."""
    length = float(np.linalg.norm(end - start))
    if length < _EPS:
        return np.zeros((0, 2, 2))
    u = (end - start) / length
    cuts, t = [], 0.0
    for a, b in sorted(gaps):
        if a > t:
            cuts.append((t, min(a, length)))
        t = max(t, b)
    if t < length:
        cuts.append((t, length))
    return np.array([[start + u * a, start + u * b] for a, b in cuts if b - a > _EPS]).reshape(-1, 2, 2)


def segments_cross(origins: np.ndarray, targets: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(N,) whether each segment origin → target (both (N, 2)) crosses any of `segments` (S, 2, 2).

    A crossing lies strictly inside origin → target (its ends may touch a segment: an object standing
    against a wall stays visible) and anywhere on the segment, its end points included (no sight
    through the joint of two walls). Parallel and collinear pairs never cross.
    """
    if len(segments) == 0 or len(origins) == 0:
        return np.zeros(len(origins), bool)
    p, r = origins[:, None, :], (targets - origins)[:, None, :]
    q, s = segments[None, :, 0], (segments[:, 1] - segments[:, 0])[None]
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = q - p
    safe = np.where(np.abs(denom) < _EPS, np.inf, denom)
    t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / safe
    u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / safe
    hit = (np.abs(denom) >= _EPS) & (t > _ENDPOINT_T) & (t < 1 - _ENDPOINT_T) & (u >= 0) & (u <= 1)
    return hit.any(axis=1)
