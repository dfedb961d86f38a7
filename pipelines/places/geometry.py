"""Places in 2D (x, y, world z-up): place polygons and which place a point is in. Line of sight past
walls (door openings leave gaps, everything else along a wall blocks) is pipelines/core/geometry2d."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely


@dataclass(frozen=True)
class Places:
    """Place polygons (each (n, 2), not closed) with ids and optional names (e.g. the true category)."""

    ids: tuple[int, ...]
    polygons: tuple[np.ndarray, ...]
    names: tuple[str | None, ...]

    def __len__(self) -> int:
        return len(self.ids)

    def locate(self, xy: np.ndarray) -> np.ndarray:
        """Index (0…P−1) of the place containing each point (N, 2), −1 outside every place; where
        polygons overlap the smallest wins (a kitchen corner inside a studio)."""
        xy = np.atleast_2d(np.asarray(xy, np.float64))
        out = np.full(len(xy), -1, np.int64)
        order = np.argsort([-shapely.Polygon(p).area for p in self.polygons])
        for i in order:
            inside = shapely.contains_xy(shapely.Polygon(self.polygons[i]), xy[:, 0], xy[:, 1])
            out[inside] = i
        return out
