"""Conversions between semmap's conventions and pycolmap's: a PinholeCamera as a PINHOLE
`pycolmap.Camera`, and T_world_cam (4×4) to and from pycolmap's `Rigid3d` cam_from_world."""

from __future__ import annotations

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.pycolmap_safe import pycolmap
from pipelines.core.se3 import invert_T


def colmap_camera(camera: PinholeCamera, camera_id: int | None = None) -> pycolmap.Camera:
    """The PINHOLE camera of `camera`'s intrinsics (with `camera_id` when it goes into a model)."""
    ids = {} if camera_id is None else {"camera_id": camera_id}
    return pycolmap.Camera(
        model="PINHOLE", width=camera.width, height=camera.height,
        params=[camera.fx, camera.fy, camera.cx, camera.cy], **ids,
    )  # fmt: skip


def cam_from_world(T_world_cam: np.ndarray) -> pycolmap.Rigid3d:
    """pycolmap's cam_from_world of a T_world_cam."""
    return pycolmap.Rigid3d(invert_T(T_world_cam)[:3])


def world_cam(cam_from_world: pycolmap.Rigid3d) -> np.ndarray:
    """T_world_cam (4×4) of a pycolmap cam_from_world."""
    return invert_T(np.vstack([cam_from_world.matrix(), [0.0, 0.0, 0.0, 1.0]]))
