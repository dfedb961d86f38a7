"""Scan reader throughput: `Scan.iter_frames()` against a plain serial cv2.imread loop over the same files.

The 7-Scenes kitchen (1000 frames, 640×480) is imported once with --link into a temporary folder.
(a) streams every frame through `Scan.iter_frames()`: RGB and depth decoded and checked, poses
checked; (b) decodes the same rgb and depth files with cv2.imread in one thread and does nothing
else. Both run in the same process, alternating, ROUNDS times; medians are reported. Target: the
reader at least as fast as the serial loop (ratio ≥ 1), since its background decoding is the floor
every stage is measured against.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import cv2

from benchmarks.common import alternate, median, require_data
from pipelines.io.config import resolve_config
from pipelines.io.importers import IMPORTERS
from pipelines.io.importers.common import ImportOptions, import_scan
from pipelines.io.scan_reader import Scan

DATASET = "7scenes_redkitchen_1000"
FORMAT = "7scenes"
ROUNDS = 5
TARGET_RATIO = 1.0


def _reader(scan: Scan) -> int:
    return sum(1 for _ in scan.iter_frames())


def _serial_imread(paths: list[tuple[str, str | None]]) -> int:
    for rgb, depth in paths:
        cv2.imread(rgb, cv2.IMREAD_COLOR)
        if depth is not None:
            cv2.imread(depth, cv2.IMREAD_UNCHANGED)
    return len(paths)


def run() -> dict[str, Any]:
    src = require_data(DATASET)
    module = IMPORTERS[FORMAT]
    with tempfile.TemporaryDirectory(prefix="semmap-bench-") as tmp:
        dst = Path(tmp) / "kitchen"
        import_scan(module.open_source(src, resolve_config(module.CONFIG)), dst, ImportOptions(link=True))
        scan = Scan.open(dst)
        paths = [
            (str(dst / r), None if d is None else str(dst / d))
            for r, d in zip(scan.rgb_paths, scan.depth_paths, strict=True)
        ]
        assert _reader(scan) == len(scan), "every frame of the kitchen must decode"  # also warms the cache
        times = alternate(
            {"reader": lambda: _reader(scan), "serial_imread": lambda: _serial_imread(paths)}, ROUNDS
        )
    n = len(paths)
    fps = {name: n / median(t) for name, t in times.items()}
    ratio = fps["reader"] / fps["serial_imread"]
    return {
        "dataset": DATASET,
        "frames": n,
        "resolution": f"{scan.camera.width}×{scan.camera.height}",
        "rounds": ROUNDS,
        "reader_workers": min(4, os.cpu_count() or 1),
        "reader_fps": round(fps["reader"], 1),
        "serial_imread_fps": round(fps["serial_imread"], 1),
        "ratio": round(ratio, 3),
        "target_ratio": TARGET_RATIO,
        "target_met": ratio >= TARGET_RATIO,
        "rounds_fps": {name: [round(n / t, 1) for t in ts] for name, ts in times.items()},
    }
