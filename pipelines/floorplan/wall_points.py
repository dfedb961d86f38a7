"""Wall pixels of one frame (issue item 1): a wall mask when the scan has one, else geometry only.

Both paths end in the same samples: camera-frame points on a stride grid whose normals (in the
gravity-aligned camera frame, R·n) are horizontal within a tolerance (Atlanta world: walls are vertical,
of any azimuth). The mask path keeps only pixels of `wall` stuff segments; the geometry path keeps all
and lets the patch size thresholds reject furniture.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.depth_normals import organized_normals
from pipelines.core.se3 import level_rotation
from pipelines.io.inputs import DetectionsSource
from pipelines.io.masks import read_mask
from pipelines.io.scan_format import check_stored_paths
from pipelines.io.tables.scan import DETECTIONS

WALL_LABEL = "wall"


@dataclass
class FramePoints:
    """One frame's samples on the stride grid (row-major (h, w) arrays flattened where noted)."""

    points_cam: np.ndarray  # (h, w, 3) camera-frame points, NaN invalid
    normals_level: np.ndarray  # (h, w, 3) normals in the camera's level frame (core.gravity.level_rotation)
    normal_ok: np.ndarray  # (h, w) bool
    wall: np.ndarray  # (h, w) bool: wall candidates
    depth_step_m: float  # quantization step of the stored depth (1 / depth_scale)


class WallMasks:
    """The `wall` stuff masks of a detections table, by frame; each frame's masks are read when asked,
    from the table's folder (the scan's, or OUT/detections/ of refine-detections)."""

    def __init__(self, source: DetectionsSource):
        self.source = source
        table_path = source.table
        table = DETECTIONS.read(
            table_path, ["frame", "label", "kind", "mask"], unreadable="unreadable detections"
        )
        frames = table.column("frame").to_numpy(zero_copy_only=False)
        check_stored_paths(table_path, table, ["mask"])
        labels = np.asarray(table.column("label").to_pylist(), dtype=object)
        kinds = np.asarray(table.column("kind").to_pylist(), dtype=object)
        masks = table.column("mask").to_pylist()
        self.by_frame: dict[int, list[str]] = defaultdict(list)
        for i in np.flatnonzero((labels == WALL_LABEL) & (kinds == "stuff")):
            self.by_frame[int(frames[i])].append(masks[i])

    @classmethod
    def open(cls, source: DetectionsSource) -> WallMasks | None:
        """The source's wall masks, or None when it has no table or no wall segment in it."""
        if not source.table.is_file():
            return None
        masks = cls(source)
        return masks if masks.by_frame else None

    def mask(self, frame: int, shape: tuple[int, int]) -> np.ndarray:
        """Union of the frame's wall masks at the image size (all False when it has none)."""
        out = np.zeros(shape, bool)
        for rel in self.by_frame.get(frame, []):
            out |= read_mask(self.source.mask_path(rel), shape[1], shape[0]) > 0
        return out


def stride_for(camera: PinholeCamera, config: dict) -> int:
    """Pixel stride of the sample grid: the image width over `sample_width`, at least 1."""
    return max(1, camera.width // config["sample_width"])


def frame_points(
    depth: np.ndarray,
    camera: PinholeCamera,
    R_world_cam: np.ndarray,
    config: dict,
    wall_mask: np.ndarray | None = None,
) -> FramePoints:
    """Back-project the stride grid, estimate normals and select the wall candidates."""
    s = stride_for(camera, config)
    d = depth[::s, ::s].astype(np.float32)
    d = np.where((d >= config["min_depth_m"]) & (d <= config["max_depth_m"]), d, np.nan)
    rays = grid_rays(camera, s)
    P = rays * d[..., None]
    n, ok = organized_normals(P, smooth=config["normal_smooth"])
    n_g = n @ level_rotation(R_world_cam).T.astype(np.float32)
    wall = ok & (np.abs(n_g[..., 2]) < np.sin(np.radians(config["horizontal_tol_deg"])))
    if wall_mask is not None:
        wall &= wall_mask[::s, ::s]
    return FramePoints(P, n_g, ok, wall, 1.0 / camera.depth_scale)


_RAYS: dict[tuple, np.ndarray] = {}


def grid_rays(camera: PinholeCamera, stride: int) -> np.ndarray:
    """(h, w, 3) float32 rays (z = 1) of the stride grid, cached per camera and stride (the openings
    cast the same samples)."""
    key = (camera, stride)
    if key not in _RAYS:
        _RAYS[key] = camera.rays()[::stride, ::stride].astype(np.float32)
    return _RAYS[key]
