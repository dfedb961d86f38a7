"""`make bench`: `semmap batch` throughput on dask.distributed, 8 synthetic scans on a LocalCluster of 2
worker processes against 1, in the same run (target: ≥ 1.7× faster). Each contender is the whole batch
as a user runs it (cluster start, every stage with --force, the history append); the two alternate
over ROUNDS rounds and the median is kept. The load average is reported: these machines are shared,
and a busy machine leaves the second worker less than a core."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

from benchmarks.common import median
from pipelines.io.config import resolve_config
from pipelines.runner.batch import run_batch
from pipelines.runner.batch_file import load_batch
from pipelines.synth import synth_stage
from pipelines.synth.synth_config import PRESETS, SPEC

SCANS = 8
ROUNDS = 2
TARGET_SPEEDUP = 1.7
SCAN_KEYS = ["frames=100", "width=160", "height=120", "gt_points_per_m2=40.0"]
PIPELINE = """name = "bench"
stages = ["refine-detections", "floorplan", "objects", "eval-floorplan", "eval-detections", "eval-objects"]
"""


def _batch(root: Path, name: str) -> Path:
    path = root / f"{name}.toml"
    path.write_text(
        f'pipeline = "pipeline.toml"\nscans = "scans/*"\noutput = "{name}"\nhistory = "{name}/h.parquet"\n'
    )
    return path


def run() -> dict:
    root = Path(tempfile.mkdtemp(prefix="semmap-bench-batch-"))
    try:
        for i in range(SCANS):
            cfg = resolve_config(SPEC, PRESETS, "tiny", overrides=[*SCAN_KEYS, f"seed={100 + i}"])
            synth_stage.run(synth_stage.Inputs(), root / "scans" / f"s{i}", cfg)
        (root / "pipeline.toml").write_text(PIPELINE)
        walls: dict[int, list[float]] = {1: [], 2: []}
        busy: dict[int, list[float]] = {1: [], 2: []}  # the scans' own seconds, summed
        load_before = os.getloadavg()[0]
        for r in range(ROUNDS):
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                batch = load_batch(_batch(root, f"w{workers}-r{r}"))
                t0 = time.perf_counter()
                result = run_batch(batch, "dask", workers=workers, force=True)
                walls[workers].append(time.perf_counter() - t0)
                busy[workers].append(sum(r.time_s for r in result.results))
                if result.failed:
                    raise RuntimeError(f"batch failed: {result.failed[0].error}")
        load_after = os.getloadavg()[0]
        one, two = median(walls[1]), median(walls[2])
        return {
            "name": "batch_dask",
            "scans": SCANS,
            "scan": "synth tiny, " + ", ".join(SCAN_KEYS),
            "stages": len(batch.pipeline.stages),
            "rounds": ROUNDS,
            "cpus": len(os.sched_getaffinity(0)),
            "load_average": {"before": load_before, "after": load_after},
            "wall_s": {"workers_1": one, "workers_2": two, "all_1": walls[1], "all_2": walls[2]},
            # scan seconds over wall seconds: how many scans ran at once on average (2 when both workers
            # were busy all along); scan seconds rising with 2 workers means they had to share cores
            "parallelism": {f"workers_{w}": median(busy[w]) / median(walls[w]) for w in (1, 2)},
            "scan_s_sum": {"workers_1": median(busy[1]), "workers_2": median(busy[2])},
            "speedup_2_vs_1": one / two,
            "target_speedup": TARGET_SPEEDUP,
            "meets_target": one / two >= TARGET_SPEEDUP,
        }
    finally:
        shutil.rmtree(root, ignore_errors=True)
