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
from pipelines.io.importers import IMPORTERS, import_stage
from pipelines.io.importers.common import ImportOptions
from pipelines.io.parallel import default_workers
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
        import_stage.run(
            import_stage.Inputs(src, FORMAT, ImportOptions(link=True)), dst, resolve_config(module.CONFIG)
        )
        scan = Scan.open(dst)
        paths = [
            (str(dst / r), None if d is None else str(dst / d))
            for r, d in zip(scan.rgb_paths, scan.depth_paths, strict=True)
        ]
        if _reader(scan) != len(scan):  # this first pass also warms the page cache
            raise RuntimeError(f"{DATASET}: {len(scan.skipped)} frames did not decode")
        load_before = os.getloadavg()[0]
        times = alternate(
            {"reader": lambda: _reader(scan), "serial_imread": lambda: _serial_imread(paths)}, ROUNDS
        )
    load_after = os.getloadavg()[0]
    n = len(paths)
    fps = {name: n / median(t.wall_s) for name, t in times.items()}
    ratio = fps["reader"] / fps["serial_imread"]
    return {
        "dataset": DATASET,
        "frames": n,
        "resolution": f"{scan.camera.width}×{scan.camera.height}",
        "rounds": ROUNDS,
        "reader_workers": default_workers(),
        # With every core busy (load ≥ cores) background decoding has no core to run on; the ratio
        # then falls to that of the CPU times below.
        "load_average": {"before": round(load_before, 2), "after": round(load_after, 2)},
        "reader_fps": round(fps["reader"], 1),
        "serial_imread_fps": round(fps["serial_imread"], 1),
        "ratio": round(ratio, 3),
        "target_ratio": TARGET_RATIO,
        "target_met": ratio >= TARGET_RATIO,
        # CPU time per frame (all threads): the reader's extra work over bare decoding, which is what
        # remains of its advantage when every core is busy.
        "cpu_ms_per_frame": {name: round(1000 * median(t.cpu_s) / n, 3) for name, t in times.items()},
        "rounds_fps": {name: [round(n / w, 1) for w in t.wall_s] for name, t in times.items()},
    }
