"""What benchmarks share: where the real data is, skipping, and alternating timed rounds."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class SkipBenchmarkError(Exception):
    """A benchmark cannot run here (e.g. its data set is missing); run_all reports and goes on."""


def data_dir() -> Path:
    """The real-data folder: $SEMMAP_DATA_DIR, default ../shared/data next to the repository."""
    return Path(os.environ.get("SEMMAP_DATA_DIR", ROOT.parent / "shared" / "data")).resolve()


def require_data(name: str) -> Path:
    path = data_dir() / name
    if not path.is_dir():
        raise SkipBenchmarkError(f"{path} not found (set SEMMAP_DATA_DIR)")
    return path


@dataclass
class Timings:
    """Per-round wall-clock and process CPU seconds (all threads) of one contender."""

    wall_s: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)


def alternate(contenders: dict[str, Callable[[], object]], rounds: int) -> dict[str, Timings]:
    """Time each contender over `rounds`, interleaved (and in reversed order every other round) so
    that drifts of a noisy machine hit every contender alike."""
    times = {name: Timings() for name in contenders}
    names = list(contenders)
    for r in range(rounds):
        for name in names if r % 2 == 0 else reversed(names):
            w0, c0 = time.perf_counter(), time.process_time()
            contenders[name]()
            times[name].wall_s.append(time.perf_counter() - w0)
            times[name].cpu_s.append(time.process_time() - c0)
    return times


def median(values: list[float]) -> float:
    return float(statistics.median(values))
