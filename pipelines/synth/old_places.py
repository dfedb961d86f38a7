"""How much of a second session looked at the old places of the objects that moved or were removed.

A change the robot never looked at cannot be noticed by any map, so the long-term evaluation counts
only changes whose old place the session saw (eval/objects/longterm.py), as it counts only objects
seen enough. Per frame and per change with an old pose, the pixels of the old box's projected rectangle
are sampled (at most `_SAMPLES` of them, each standing for its share of the rectangle) and a pixel sees
the old place when its ray enters the old box no farther than the rendered surface (+`_TOLERANCE_M`):
the place is in view, and whatever is there now (nothing, the wall behind, another object) is seen.
"""

from __future__ import annotations

import numpy as np

from pipelines.core.boxes3d import box_corners, ray_box_intervals
from pipelines.core.camera import PinholeCamera

_SAMPLES = 400
_TOLERANCE_M = 0.02


class OldPlaceVisibility:
    """Accumulates, over the frames of a session, the pixels that saw each change's old place."""

    def __init__(self, changes: list[dict], camera: PinholeCamera):
        self.camera = camera
        self.rows = [k for k, c in enumerate(changes) if c.get("old_centre") is not None]
        self.centres = np.array([changes[k]["old_centre"] for k in self.rows], float).reshape(-1, 3)
        self.sizes = np.array([changes[k]["old_size"] for k in self.rows], float).reshape(-1, 3)
        self.yaws = np.array([changes[k]["old_yaw"] for k in self.rows], float)
        self.pixels = np.zeros(len(self.rows))

    def add(self, T_world_cam: np.ndarray, depth: np.ndarray) -> None:
        """One frame: its pose and its rendered z-depth (0 = no surface)."""
        cam, R, eye = self.camera, T_world_cam[:3, :3], T_world_cam[:3, 3]
        for k in range(len(self.rows)):
            pc = (box_corners(self.centres[k], self.sizes[k], self.yaws[k]) - eye) @ R
            if np.any(pc[:, 2] <= 0.05):
                continue  # behind or around the camera: not looked at from here
            u = cam.fx * pc[:, 0] / pc[:, 2] + cam.cx
            v = cam.fy * pc[:, 1] / pc[:, 2] + cam.cy
            u0, u1 = max(u.min(), 0.0), min(u.max(), cam.width - 1.0)
            v0, v1 = max(v.min(), 0.0), min(v.max(), cam.height - 1.0)
            if u1 < u0 or v1 < v0:
                continue
            area = (u1 - u0 + 1) * (v1 - v0 + 1)
            n = int(np.clip(np.sqrt(_SAMPLES * (u1 - u0 + 1) / (v1 - v0 + 1)), 1, _SAMPLES))
            m = int(np.clip(_SAMPLES // n, 1, _SAMPLES))
            uu, vv = np.meshgrid(np.linspace(u0, u1, n), np.linspace(v0, v1, m))
            uu, vv = uu.ravel(), vv.ravel()
            rays = np.stack([(uu - cam.cx) / cam.fx, (vv - cam.cy) / cam.fy, np.ones_like(uu)], axis=1) @ R.T
            t_in, t_out = ray_box_intervals(
                self.centres[k : k + 1], self.sizes[k : k + 1], self.yaws[k : k + 1], eye, rays
            )
            d = depth[np.round(vv).astype(int), np.round(uu).astype(int)]
            enters = t_out[0] >= np.maximum(t_in[0], 0.0)
            seen = enters & ((d <= 0) | (d >= t_in[0] - _TOLERANCE_M))
            self.pixels[k] += area * seen.mean()

    def annotate(self, changes: list[dict]) -> None:
        """Write `old_place_seen_px` (pixels at this camera's resolution) into the changes."""
        for k, row in enumerate(self.rows):
            changes[row]["old_place_seen_px"] = int(np.round(self.pixels[k]))
