"""Replica as rendered for NICE-SLAM: `results/frame%06d.jpg`, `results/depth%06d.png`, `traj.txt`.

`traj.txt` holds one row of 16 numbers per frame: the 4×4 camera-to-world pose (OpenCV camera
axes), row-major. The renders share one pinhole camera (NICE-SLAM's replica.yaml defaults below) and
depth PNGs scaled by 6553.5. Replica's world is not z-up guaranteed: the floor plane decides.
"""

from __future__ import annotations

from pathlib import Path

from pipelines.core.camera import PinholeCamera
from pipelines.io.config import Param
from pipelines.io.importers.common import SourceFrame, SourceScan
from pipelines.io.importers.parsing import read_numbers

NAME = "replica"
SUMMARY = "Replica (NICE-SLAM renders): results/frame*.jpg, results/depth*.png, traj.txt"
CONFIG = {
    "width": Param(1200, "image width (px)"),
    "height": Param(680, "image height (px)"),
    "fx": Param(600.0, "focal length x (px)"),
    "fy": Param(600.0, "focal length y (px)"),
    "cx": Param(599.5, "principal point x (px)"),
    "cy": Param(339.5, "principal point y (px)"),
    "depth_scale": Param(6553.5, "depth PNG units per metre"),
    "fps": Param(30.0, "frame rate that makes timestamps (frame index / fps)"),
    "trajectory": Param("traj.txt", "trajectory file inside SRC (16 numbers per line)"),
    "results": Param("results", "image folder inside SRC"),
}


def open_source(src: Path, config: dict) -> SourceScan:
    traj = src / config["trajectory"]
    poses = read_numbers(traj, (-1, 16), "trajectory (a row-major 4×4 pose per line)").reshape(-1, 4, 4)
    images = src / config["results"]
    frames = [
        SourceFrame(
            frame=i,
            timestamp=i / config["fps"],
            T_world_cam=T,
            rgb=images / f"frame{i:06d}.jpg",
            depth=images / f"depth{i:06d}.png",
            pose_source=f"{traj} (row {i + 1})",
        )
        for i, T in enumerate(poses)
    ]
    camera = PinholeCamera(
        config["width"],
        config["height"],
        config["fx"],
        config["fy"],
        config["cx"],
        config["cy"],
        config["depth_scale"],
    )
    return SourceScan(
        name=src.name,
        camera=camera,
        frames=frames,
        source={"format": NAME, "path": str(src.absolute()), "trajectory": config["trajectory"]},
        up=None,
    )
