"""`semmap detect` throughput on the 7-Scenes kitchen: YOLOX-Nano and NanoDet-m against the decode floor.

The kitchen (every SEMMAP_BENCH_DETECT_STRIDE-th of its 1000 frames, default 4: 250 frames, 640×480,
depth registered) is imported once with --link. Contenders, interleaved over ROUNDS rounds (medians):
the decode floor (`Scan.iter_frames()`: colour and depth decoded and checked, nothing else: what every
stage costs at least), and the stage with each shipped model (YOLOX-Nano 416, NanoDet-m 320 and 416,
and YOLOX with --batch 4), masks from depth, writing detections.parquet and the mask PNGs. Reported:
frames/s of the frame loop (decode to the last mask written), its ratio to the floor, and the
per-step milliseconds per frame. Target: ≥ 10 frames/s for every model.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.common import median, require_data
from pipelines.detections import detect_stage
from pipelines.detections.detect_config import CONFIG
from pipelines.io.config import resolve_config
from pipelines.io.importers import IMPORTERS, import_stage
from pipelines.io.importers.common import ImportOptions
from pipelines.io.scan_reader import Scan

DATASET = "7scenes_redkitchen_1000"
FORMAT = "7scenes"
STRIDE = int(os.environ.get("SEMMAP_BENCH_DETECT_STRIDE", 4))
ROUNDS = 2
TARGET_FPS = 10.0
MODELS = {  # contender → (model file under the data folder, arch, --set overrides)
    "yolox_nano_416": ("models/yolox_nano/yolox_nano.onnx", "yolox", []),
    "nanodet_m_320": ("models/nanodet_m/nanodet_m_320.onnx", "nanodet", []),
    "nanodet_m_416": ("models/nanodet_m/nanodet_m_416.onnx", "nanodet", []),
    "yolox_nano_416_batch4": ("models/yolox_nano/yolox_nano.onnx", "yolox", ["batch=4"]),
}
STEPS = ("decode_wait", "preprocess", "inference", "decode_nms", "masks", "write", "mask_png")


def _decode(scan: Scan) -> float:
    """Frames per second of decoding every frame's colour and depth with the scan reader."""
    t = time.perf_counter()
    n = sum(1 for _ in scan.iter_frames())
    return n / (time.perf_counter() - t)


def run() -> dict[str, Any]:
    data = require_data(DATASET).parent
    module = IMPORTERS[FORMAT]
    load_before = os.getloadavg()[0]
    results: dict[str, list[dict]] = {name: [] for name in MODELS}
    floor: list[float] = []
    with tempfile.TemporaryDirectory(prefix="semmap-bench-detect-") as tmp:
        dst = Path(tmp) / "kitchen"
        inputs = import_stage.Inputs(data / DATASET, FORMAT, ImportOptions(link=True, stride=STRIDE))
        import_stage.run(inputs, dst, resolve_config(module.CONFIG))
        _decode(Scan.open(dst))  # warms the page cache
        for r in range(ROUNDS):
            names = list(MODELS) if r % 2 == 0 else list(reversed(MODELS))
            floor.append(_decode(Scan.open(dst)))
            for name in names:
                path, arch, sets = MODELS[name]
                config = resolve_config(CONFIG, overrides=sets)
                inputs = detect_stage.Inputs(Scan.open(dst), data / path, arch)
                res = detect_stage.run(inputs, dst, config, force=True)  # every round is timed
                results[name].append(res.counts | {"timings_s": res.timings_s})
    frames = results["yolox_nano_416"][0]["frames"]
    floor_fps = median(floor)
    out: dict[str, Any] = {
        "dataset": DATASET,
        "stride": STRIDE,
        "frames": frames,
        "resolution": "640×480",
        "rounds": ROUNDS,
        "load_average": {"before": round(load_before, 2), "after": round(os.getloadavg()[0], 2)},
        "decode_only_fps": round(floor_fps, 1),
        "target_fps": TARGET_FPS,
    }
    for name, runs in results.items():
        fps = median([c["fps"] for c in runs])
        best = min(runs, key=lambda c: c["timings_s"]["frame_loop"])
        out[name] = {
            "fps": round(fps, 2),
            "ratio_to_decode": round(fps / floor_fps, 3),
            "target_met": fps >= TARGET_FPS,
            "detections_per_frame": round(best["things"] / best["frames"], 2),
            "depth_mask_share": round(best["depth_masks"] / max(best["things"], 1), 3),
            "ms_per_frame": {s: round(1000 * best["timings_s"][s] / best["frames"], 2) for s in STEPS},
            "rounds_fps": [c["fps"] for c in runs],
        }
    out["all_targets_met"] = all(out[name]["target_met"] for name in MODELS)
    return out
