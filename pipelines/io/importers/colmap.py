"""COLMAP: a sparse model (text or binary, read with pycolmap) and its images folder; no depth.

The model folder is `model` when set, else the first of `sparse/0`, `sparse`, `reconstruction` and
SRC itself that holds `cameras.txt` or `cameras.bin`. One undistorted pinhole camera (PINHOLE or
SIMPLE_PINHOLE) is supported: undistort other models first (`colmap image_undistorter`). Registered
images become frames in name order (timestamp = position in that order, in seconds); the model's
3D points let the common code find the floor plane. SfM models have an arbitrary scale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.colmap import world_cam
from pipelines.core.pycolmap_safe import pycolmap
from pipelines.errors import BadInputError
from pipelines.io.config import Param
from pipelines.io.importers.common import SourceFrame, SourceScan

NAME = "colmap"
SUMMARY = "COLMAP sparse model (text or binary) with its images/ folder, no depth"
CONFIG = {
    "model": Param("", "model folder inside SRC; empty: first of sparse/0, sparse, reconstruction, SRC"),
    "images": Param("images", "image folder inside SRC (image names in the model are relative to it)"),
}

MODEL_CANDIDATES = ("sparse/0", "sparse", "reconstruction", ".")
PINHOLE_MODELS = ("PINHOLE", "SIMPLE_PINHOLE")


def find_model(src: Path, model: str) -> Path:
    """The model folder: the configured one, else the first candidate holding cameras.txt/.bin."""
    candidates = [model] if model else MODEL_CANDIDATES
    for c in candidates:
        folder = src / c
        if any((folder / f"cameras.{ext}").is_file() for ext in ("txt", "bin")):
            return folder
    tried = ", ".join(str(src / c) for c in candidates)
    raise BadInputError(src, f"no COLMAP model (cameras.txt or cameras.bin) in {tried}")


def _camera(folder: Path, rec: pycolmap.Reconstruction) -> PinholeCamera:
    cameras_file = next(f for f in (folder / "cameras.txt", folder / "cameras.bin") if f.is_file())
    if len(rec.cameras) != 1:
        raise BadInputError(
            cameras_file, f"{len(rec.cameras)} cameras; only single-camera models are supported"
        )
    cam = next(iter(rec.cameras.values()))
    model = cam.model.name
    if model not in PINHOLE_MODELS:
        raise BadInputError(
            cameras_file,
            f"camera model {model} has lens distortion; undistort the images first "
            "(colmap image_undistorter) and import the undistorted model",
        )
    return PinholeCamera(
        cam.width,
        cam.height,
        cam.focal_length_x,
        cam.focal_length_y,
        cam.principal_point_x,
        cam.principal_point_y,
    )


def open_source(src: Path, config: dict) -> SourceScan:
    folder = find_model(src, config["model"])
    try:
        rec = pycolmap.Reconstruction(str(folder))
    except (ValueError, RuntimeError) as exc:
        raise BadInputError(folder, f"unreadable COLMAP model ({str(exc).splitlines()[0]})") from None
    camera = _camera(folder, rec)
    images = src / config["images"]
    if not images.is_dir():
        raise BadInputError(images, "missing images folder")
    registered = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    if not registered:
        raise BadInputError(folder, "no registered image")
    frames = [
        SourceFrame(
            frame=im.image_id,
            timestamp=float(k),
            T_world_cam=world_cam(im.cam_from_world()),
            rgb=images / im.name,
            depth=None,
            pose_source=f"{folder} (image {im.image_id} {im.name})",
        )
        for k, im in enumerate(registered)
    ]
    points = np.array([p.xyz for p in rec.points3D.values()], dtype=float).reshape(-1, 3)
    return SourceScan(
        name=src.name,
        camera=camera,
        frames=frames,
        source={
            "format": NAME,
            "path": str(src.absolute()),
            "model": str(folder.relative_to(src)),
            "images_unregistered": len(rec.images) - len(registered),
            "points3D": len(points),
            "scale": "arbitrary (SfM)",
        },
        up=None,
        points_world=points,
    )
