"""Open3D / Redwood RGB-D: `*.log` trajectory (camera-to-world per frame), `color/`, `depth/`.

The log format repeats a header line `id id frame` followed by four rows of the 4×4 pose. Colour
and depth are paired by `rgbd.match` when present, else by sorted file name. Intrinsics default to
the PrimeSense camera Open3D uses (525, 525, 319.5, 239.5), depth in millimetres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError
from pipelines.io.config import Param
from pipelines.io.images import read_rgb
from pipelines.io.importers.common import SourceFrame, SourceScan

NAME = "redwood"
SUMMARY = "Open3D/Redwood: *.log trajectory with color/ and depth/ folders"
CONFIG = {
    "trajectory": Param("trajectory.log", "trajectory file (camera-to-world poses) inside SRC"),
    "fx": Param(525.0, "focal length x (px)"),
    "fy": Param(525.0, "focal length y (px)"),
    "cx": Param(319.5, "principal point x (px)"),
    "cy": Param(239.5, "principal point y (px)"),
    "depth_scale": Param(1000.0, "depth PNG units per metre"),
    "fps": Param(30.0, "frame rate used to make timestamps (the format has none)"),
}


def read_log(path: Path) -> list[tuple[int, np.ndarray, int]]:
    """Parse a Redwood .log file: (frame index, 4×4 pose, line number of the header) per entry."""
    if not path.is_file():
        raise BadInputError(path, "missing trajectory file")
    lines = [ln.split() for ln in path.read_text().splitlines()]
    entries = []
    i = 0
    while i < len(lines):
        if not lines[i]:
            i += 1
            continue
        try:
            frame = int(lines[i][2]) if len(lines[i]) >= 3 else int(lines[i][0])
            rows = [[float(x) for x in lines[i + k]] for k in range(1, 5)]
        except (ValueError, IndexError):
            raise BadInputError(
                path, f"line {i + 1}: expected a header and four rows of a 4×4 matrix"
            ) from None
        if any(len(r) != 4 for r in rows):
            raise BadInputError(path, f"line {i + 2}: pose rows must have four numbers")
        entries.append((frame, np.array(rows), i + 1))
        i += 5
    if not entries:
        raise BadInputError(path, "no poses")
    return entries


def _pairs(src: Path) -> list[tuple[Path, Path]]:
    match = src / "rgbd.match"
    if match.is_file():
        pairs = []
        for n, line in enumerate(match.read_text().splitlines(), 1):
            parts = line.split()
            if len(parts) != 2:
                raise BadInputError(match, f"line {n}: expected 'depth_path color_path'")
            pairs.append((src / parts[1], src / parts[0]))
        return pairs
    colors = sorted(p for p in (src / "color").glob("*") if p.suffix.lower() in (".jpg", ".png"))
    depths = sorted((src / "depth").glob("*.png"))
    if not colors:
        raise BadInputError(src / "color", "no colour images")
    if len(colors) != len(depths):
        raise BadInputError(src / "depth", f"{len(depths)} depth images for {len(colors)} colour images")
    return list(zip(colors, depths, strict=True))


def open_source(src: Path, config: dict) -> SourceScan:
    traj = src / config["trajectory"]
    entries = read_log(traj)
    pairs = _pairs(src)
    if len(entries) != len(pairs):
        raise BadInputError(traj, f"{len(entries)} poses for {len(pairs)} image pairs")
    h, w = read_rgb(pairs[0][0]).shape[:2]
    camera = PinholeCamera(
        w, h, config["fx"], config["fy"], config["cx"], config["cy"], config["depth_scale"]
    )
    frames = [
        SourceFrame(
            frame=i, timestamp=i / config["fps"], T_world_cam=T, rgb=c, depth=d, pose_source=f"{traj}:{line}"
        )
        for i, ((_, T, line), (c, d)) in enumerate(zip(entries, pairs, strict=True))
    ]
    return SourceScan(
        name=src.name,
        camera=camera,
        frames=frames,
        source={"format": NAME, "path": str(src.absolute()), "trajectory": str(traj.name)},
        up=None,
    )
