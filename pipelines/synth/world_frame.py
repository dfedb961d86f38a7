"""The world frame of a synthetic scan: G = (turn by `world_yaw_deg` about z, then move by `world_offset_m`)
applied to the layout's own frame.

A layout is planned and rendered in its own frame (images do not depend on G); everything written with
world coordinates is expressed in the world frame: poses T_world_cam ← G·T, pose covariances
C ← B C Bᵀ with B = blockdiag(R_G, R_G) (both the δt and the δφ block of DESIGN.md's 6×6 are
world-frame vectors: G·perturb(T, ξ) = perturb(G·T, B ξ)), the layout, points and object changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipelines.core.se3 import make_T, so3_exp, transform_points
from pipelines.errors import ConfigError
from pipelines.synth.layout import Layout


@dataclass(frozen=True)
class WorldFrame:
    """G: rotation `yaw` (rad) about z, then translation (x, y) = `offset` (m)."""

    offset: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0

    @classmethod
    def from_config(cls, config: dict) -> WorldFrame:
        """From the synth keys `world_offset_m` ([x, y]) and `world_yaw_deg`."""
        offset = config["world_offset_m"]
        if len(offset) != 2:
            raise ConfigError("world_offset_m", f"must be [x, y] (2 numbers), got {offset!r}")
        return cls((float(offset[0]), float(offset[1])), math.radians(config["world_yaw_deg"]))

    @property
    def matrix(self) -> np.ndarray:
        """G as a 4×4 rigid transform (world ← layout)."""
        return make_T(so3_exp([0.0, 0.0, self.yaw]), [*self.offset, 0.0])

    def poses(self, T: np.ndarray) -> np.ndarray:
        """(N, 4, 4) poses G·T."""
        return self.matrix @ np.asarray(T, float)

    def covariances(self, C: np.ndarray | None) -> np.ndarray | None:
        """(N, 6, 6) pose covariances B C Bᵀ, B = blockdiag(R_G, R_G) (None stays None)."""
        if C is None:
            return None
        B = np.kron(np.eye(2), self.matrix[:3, :3])
        return B @ np.asarray(C, float) @ B.T

    def points(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points G·p."""
        return transform_points(self.matrix, np.asarray(points, float))

    def layout(self, layout: Layout) -> Layout:
        return layout.transformed(self.offset, self.yaw)

    def changes(self, changes: list[dict]) -> list[dict]:
        """gt/changes.json rows with their old and new centres and old yaw in the world frame."""
        out = []
        for row in changes:
            row = dict(row)
            for key in ("old_centre", "new_centre"):
                if row.get(key) is not None:
                    row[key] = self.points(np.asarray([row[key]]))[0].tolist()
            if row.get("old_yaw") is not None:
                row["old_yaw"] = row["old_yaw"] + self.yaw
            out.append(row)
        return out
