"""ScanNet, as exported by its SensReader: `color/N.jpg`, `depth/N.png`, `pose/N.txt`, `intrinsic/`.

Depth (uint16 mm, usually 640×480) is registered to colour (usually 1296×968) by the exporter, so
the scan uses the depth camera (`intrinsic/intrinsic_depth.txt`, a 4×4 matrix) and the colour images
resized to the depth resolution. Frames are numbered by N (numeric order). Poses are camera to
world; ScanNet marks lost tracking with `-inf` rows, and those frames are skipped by the common code.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError
from pipelines.io.config import Param
from pipelines.io.images import read_depth_raw
from pipelines.io.importers.common import RgbTransform, SourceFrame, SourceScan
from pipelines.io.importers.parsing import numbered_files, read_numbers, read_pose_file

NAME = "scannet"
SUMMARY = "ScanNet export: color/, depth/, pose/, intrinsic/ (colour resized to the depth camera)"
CONFIG = {
    "depth_scale": Param(1000.0, "depth PNG units per metre (ScanNet: millimetres)"),
    "fps": Param(30.0, "frame rate that makes timestamps (N / fps)"),
}

INTRINSICS = Path("intrinsic") / "intrinsic_depth.txt"


def open_source(src: Path, config: dict) -> SourceScan:
    K = read_numbers(src / INTRINSICS, (4, 4), "4×4 intrinsic matrix")
    colour = numbered_files(src / "color", r"(\d+)\.jpg")
    depth = numbered_files(src / "depth", r"(\d+)\.png")
    pose = numbered_files(src / "pose", r"(\d+)\.txt")
    if not colour or not depth:
        raise BadInputError(src / ("color" if not colour else "depth"), "no N.jpg / N.png images")
    frames = []
    for i in sorted(colour.keys() | depth.keys() | pose.keys()):
        pose_path = pose.get(i, src / "pose" / f"{i}.txt")
        T, problem = read_pose_file(pose_path)
        frames.append(
            SourceFrame(
                frame=i,
                timestamp=i / config["fps"],
                T_world_cam=T,
                rgb=colour.get(i, src / "color" / f"{i}.jpg"),
                depth=depth.get(i, src / "depth" / f"{i}.png"),
                pose_source=str(pose_path),
                broken=problem,
            )
        )
    h, w = read_depth_raw(next(iter(depth.values()))).shape
    camera = PinholeCamera(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2], config["depth_scale"])
    return SourceScan(
        name=src.name,
        camera=camera,
        frames=frames,
        source={"format": NAME, "path": str(src.absolute()), "intrinsics": str(INTRINSICS)},
        up=None,
        rgb_transform=_resize_to((w, h)),
    )


def _resize_to(size: tuple[int, int]) -> RgbTransform:
    """Colour image → the depth camera's resolution (area interpolation: a downscale)."""

    def resize(rgb: np.ndarray) -> np.ndarray:
        if (rgb.shape[1], rgb.shape[0]) == size:
            return rgb
        return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)

    return resize
