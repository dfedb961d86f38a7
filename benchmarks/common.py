"""What benchmarks share: where the real data is, skipping, and alternating timed rounds."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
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


def alternate(contenders: dict[str, Callable[[], object]], rounds: int) -> dict[str, list[float]]:
    """Wall-clock seconds of each contender over `rounds`, interleaved (and in reversed order every
    other round) so that drifts of a noisy machine hit every contender alike."""
    times: dict[str, list[float]] = {name: [] for name in contenders}
    names = list(contenders)
    for r in range(rounds):
        for name in names if r % 2 == 0 else reversed(names):
            t0 = time.perf_counter()
            contenders[name]()
            times[name].append(time.perf_counter() - t0)
    return times


def median(values: list[float]) -> float:
    return float(statistics.median(values))
