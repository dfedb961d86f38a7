"""A procedural surface texture: periodic multi-octave noise with a mip-map, sampled with OpenCV.

The noise is white noise shaped in the Fourier domain (amplitude ∝ f^-0.6, flatter than pink noise so
fine detail keeps its contrast, between 4 texels and the texture size), so it is periodic (tiles
seamlessly), rich at every scale (thousands of SIFT/ORB/AKAZE keypoints per frame), and its mip
levels are the same spectrum truncated, not blurred copies. The
renderer samples it at texture coordinates computed from the 3D hit point, so the pattern is fixed
to the surface and repeatable across views; the level follows the pixel's footprint (no aliasing).
"""

from __future__ import annotations

import cv2
import numpy as np

_CHUNK = 1024  # cv2.remap maps must be narrower than 32767


class NoiseTexture:
    """Periodic noise of size × size texels and its mip levels (each half the previous one)."""

    def __init__(self, seed: int = 0, size: int = 1024, levels: int = 5, finest_period: float = 4.0):
        rng = np.random.default_rng(seed)
        spectrum = np.fft.rfft2(rng.standard_normal((size, size)))
        fy = np.fft.fftfreq(size)[:, None] * size
        fx = np.fft.rfftfreq(size)[None, :] * size
        f = np.hypot(fx, fy)
        band = (f >= 2) & (f <= size / finest_period)
        spectrum *= np.where(band, np.maximum(f, 1.0) ** -0.6, 0.0)
        self.levels: list[np.ndarray] = []
        scale = None
        for k in range(levels):
            m = size >> k
            half = m // 2
            sub = np.concatenate([spectrum[:half, : half + 1], spectrum[size - half :, : half + 1]])
            img = np.fft.irfft2(sub, s=(m, m)) * (m / size) ** 2
            scale = scale or 1.0 / (2.5 * img.std())
            # a soft contrast curve turns the noise into blobs with edges: keypoints at every scale
            self.levels.append((0.5 + 0.5 * np.tanh(img * scale * 2.0)).astype(np.float32))

    def sample(self, u: np.ndarray, v: np.ndarray, footprint: np.ndarray) -> np.ndarray:
        """Texture values in [0, 1] at texel coordinates (u, v), |u|, |v| < 2¹⁵; footprint = texels per pixel.

        Pixels whose footprint is at most a texel read the finest level (at 640×480 nearly all of
        them); the others are trilinear: their level of detail's two nearest levels, blended.
        """
        out = _remap(self.levels[0], u, v)
        coarse = np.flatnonzero(footprint > 1)
        if not coarse.size:
            return out
        u, v = u[coarse], v[coarse]
        lod = np.minimum(np.log2(footprint[coarse]), np.float32(len(self.levels) - 1))
        k0 = lod.astype(np.int32)  # floor: lod > 0
        frac = lod - k0
        value = np.zeros(len(coarse), np.float32)
        for k, level in enumerate(self.levels):
            w = np.where(k0 == k, 1 - frac, 0) + np.where(k0 == k - 1, frac, 0)
            sel = np.flatnonzero(w > 0)
            if sel.size:
                s = np.float32(0.5**k)
                value[sel] += w[sel] * _remap(level, u[sel] * s, v[sel] * s)
        out[coarse] = value
        return out


def _remap(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear, wrapping lookup of (N,) coordinates, in rows of _CHUNK values."""
    n = len(u)
    rows = -(-n // _CHUNK)
    maps = np.zeros((2, rows * _CHUNK), np.float32)
    maps[0, :n], maps[1, :n] = u, v
    mu, mv = maps.reshape(2, rows, _CHUNK)
    return cv2.remap(image, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).reshape(-1)[:n]
