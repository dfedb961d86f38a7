"""Small scan folders for tests, written with the real ScanWriter (not the synthetic generator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import make_T, so3_exp
from pipelines.io.scan_format import ScanMeta
from pipelines.io.scan_writer import ScanWriter


def make_scan(
    root: Path,
    frames: int = 8,
    width: int = 64,
    height: int = 48,
    *,
    depth: bool = True,
    pose_cov: bool = True,
    seed: int = 0,
    wall_m: float = 2.0,
    depth_scale: float = 1000.0,
) -> Path:
    """A camera moving 5 cm per frame along x in front of a wall `wall_m` away, with noise texture; every
    depth pixel reads the same value (one quantized step at `depth_scale`)."""
    rng = np.random.default_rng(seed)
    camera = PinholeCamera(
        width, height, 0.9 * width, 0.9 * width, width / 2 - 0.5, height / 2 - 0.5, depth_scale
    )
    meta = ScanMeta(name=root.name, camera=camera, source={"format": "test"}, labels=["chair", "table"])
    # Camera looks along world +y (forward), z-up world: R_world_cam maps cam z→world y, cam y→world −z.
    R = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    with ScanWriter(root, meta, rgb_ext=".png") as w:
        for i in range(frames):
            T = make_T(so3_exp([0, 0, 0.01 * i]) @ R, [0.05 * i, 0.0, 1.2])
            rgb = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
            d = np.full((height, width), wall_m, np.float32) if depth else None
            cov = np.diag([1e-4] * 3 + [1e-5] * 3) if pose_cov else None
            w.add_frame(i, i / 30.0, T, rgb=rgb, depth_m=d, pose_cov=cov)
    return root
