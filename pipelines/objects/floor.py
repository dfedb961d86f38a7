"""The floor's height, estimated while streaming: a histogram of the heights of depth samples well below
the camera; the floor is its lowest level seen in quantity: at least `_LEVEL_SHARE` of the strongest
level (table tops and seats can outnumber the floor in a kitchen, but lie above it), or as many samples
as `_LEVEL_FRAMES` frames' sampled pixels, whatever the strongest holds. The second rule keeps the
floor once it has been seen: on the 7-Scenes kitchen the camera looks at the table for hundreds of
frames, the table top grew to five times the floor's samples by frame 600, and the floor jumped up to
the table top, removing its points as floor (the table became a 6 cm slab). A level that well
supported only ever moves down. The world is z-up (DESIGN.md).

Object masks bleed onto the floor around an object's base, and the floor is depth-continuous with the
object there, so no depth gating separates them; points within a margin of the floor are dropped and
an object whose points reach down to that margin rests on the floor.
"""

from __future__ import annotations

import numpy as np

_BIN_M = 0.02
_RANGE_M = (-10.0, 10.0)
_BELOW_CAMERA_M = 0.5  # only samples this far below the camera can be floor
_MIN_SAMPLES = 500
_LEVEL_SHARE = 0.2
_LEVEL_FRAMES = 0.5  # a level with half a frame's samples (2400 at 640 × 480) is a surface, not noise
_STRIDE = 8


class FloorEstimate:
    """Running histogram of low sample heights; `height` is None until enough samples were seen."""

    def __init__(self) -> None:
        n = int((_RANGE_M[1] - _RANGE_M[0]) / _BIN_M)
        self.hist = np.zeros(n, np.int64)
        self.frame_samples = 0  # sampled pixels of a frame

    def add(self, depth: np.ndarray, T_world_cam: np.ndarray, rays: np.ndarray) -> None:
        """Add a frame's depth samples; `rays` (N, 3): the camera rays of `sampled(depth)`'s pixels
        (`sampled(camera.rays())`)."""
        d = sampled(depth).ravel()
        self.frame_samples = max(self.frame_samples, d.size)
        ok = np.isfinite(d) & (d > 0)
        z = (rays[ok] @ T_world_cam[2, :3]) * d[ok] + T_world_cam[2, 3]
        z = z[z < T_world_cam[2, 3] - _BELOW_CAMERA_M]
        idx = ((z - _RANGE_M[0]) / _BIN_M).astype(np.int64)
        idx = idx[(idx >= 0) & (idx < len(self.hist))]
        self.hist += np.bincount(idx, minlength=len(self.hist))

    @property
    def height(self) -> float | None:
        if self.hist.sum() < _MIN_SAMPLES:
            return None
        smooth = np.convolve(self.hist, [1, 1, 1], mode="same")  # a level straddling two bins counts once
        enough = min(_LEVEL_SHARE * smooth.max(), _LEVEL_FRAMES * self.frame_samples)
        strong = np.flatnonzero(smooth >= enough)
        return float(_RANGE_M[0] + (strong[0] + 0.5) * _BIN_M)


def sampled(image: np.ndarray) -> np.ndarray:
    """The pixels FloorEstimate uses (every 8th in both directions)."""
    return image[::_STRIDE, ::_STRIDE]
