"""Run every `benchmarks/bench_*.py` (each a `run() -> dict`), print a table each, write results/<name>.json.

python -m benchmarks.run_all            # all benchmarks
python -m benchmarks.run_all reader     # only bench_reader
python -m benchmarks.run_all startup    # only bench_startup: `semmap --version`, `--help`, `validate`
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import platform
import sys
import time
import traceback
from datetime import UTC, datetime
from typing import Any

from rich.console import Console
from rich.table import Table

import benchmarks
from benchmarks.common import ROOT, SkipBenchmarkError
from eval.report import flatten

RESULTS = ROOT / "benchmarks" / "results"


def discover() -> list[str]:
    """The names (without `bench_`) of the benchmark modules, sorted."""
    return sorted(
        m.name[len("bench_") :]
        for m in pkgutil.iter_modules(benchmarks.__path__)
        if m.name.startswith("bench_")
    )


def render(name: str, result: dict[str, Any]) -> Table:
    table = Table(title=f"bench {name}", title_justify="left")
    table.add_column("metric", style="bold")
    table.add_column("value", justify="right")
    for k, v in flatten(result):
        table.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    return table


def run(names: list[str]) -> int:
    """Run the named benchmarks; the exit code is 1 if any of them failed (a skip is not a failure)."""
    console = Console()
    RESULTS.mkdir(exist_ok=True)
    failed = 0
    for name in names:
        module = importlib.import_module(f"benchmarks.bench_{name}")
        t0 = time.perf_counter()
        try:
            result = module.run()
        except SkipBenchmarkError as exc:
            console.print(f"[yellow]bench {name} skipped:[/] {exc}")
            continue
        except Exception:  # report and go on with the other benchmarks
            console.print(f"[red]bench {name} failed[/]\n{traceback.format_exc()}")
            failed += 1
            continue
        record = {
            "benchmark": name,
            "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": {
                "platform": platform.platform(),
                "python": platform.python_version(),
                "cpus": _cpus(),
            },
            "wall_s": round(time.perf_counter() - t0, 2),
            **result,
        }
        console.print(render(name, record))
        (RESULTS / f"{name}.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return 1 if failed else 0


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def main() -> None:
    available = discover()
    names = sys.argv[1:] or available
    unknown = sorted(set(names) - set(available))
    if unknown:
        sys.exit(f"unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(available)}")
    sys.exit(run(names))


if __name__ == "__main__":
    main()
