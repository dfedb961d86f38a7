"""Pinhole camera model (OpenCV frame: x right, y down, z forward): projection and back-projection."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an undistorted pinhole camera, plus the scan's depth PNG scale."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 1000.0

    @property
    def K(self) -> np.ndarray:
        """3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict:
        return asdict(self)

    def scaled(self, width: int, height: int) -> PinholeCamera:
        """The same camera at another resolution (pixel-centre convention of OpenCV)."""
        sx, sy = width / self.width, height / self.height
        return PinholeCamera(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            self.depth_scale,
        )

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) and depths (N,) of camera-frame points (N, 3); depth ≤ 0 means behind."""
        z = points_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * points_cam[:, 0] / z + self.cx
            v = self.fy * points_cam[:, 1] / z + self.cy
        return np.stack([u, v], axis=1), z

    def project_jacobian(self, point_cam: np.ndarray) -> np.ndarray:
        """2×3 Jacobian of the pixel with respect to the camera-frame point."""
        x, y, z = point_cam
        return np.array([[self.fx / z, 0.0, -self.fx * x / z**2], [0.0, self.fy / z, -self.fy * y / z**2]])

    def backproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) of pixels (N, 2) at z-depths (N,)."""
        x = (pixels[:, 0] - self.cx) / self.fx * depth
        y = (pixels[:, 1] - self.cy) / self.fy * depth
        return np.stack([x, y, depth], axis=1)

    def rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame rays with z = 1 through every pixel centre."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u, float)], -1)

    def depth_to_points(self, depth: np.ndarray, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Back-project a depth image (metres, 0/NaN invalid): points (N, 3) and their (v, u) pixels."""
        d = depth[::stride, ::stride]
        vv, uu = np.nonzero(np.isfinite(d) & (d > 0))
        z = d[vv, uu].astype(np.float64)
        pix = np.stack([uu * stride, vv * stride], axis=1).astype(np.float64)
        return self.backproject(pix, z), np.stack([vv * stride, uu * stride], axis=1)
