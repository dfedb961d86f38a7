"""`make bench`: how long `semmap` takes to start, the floor of every command and all a user waits for in
`semmap --version`, `semmap --help` and `semmap validate example_data/home3` (the first commands a new
user types). Each command is a fresh process, as the console script starts it, next to `python -c pass`
(the interpreter alone) in the same run; the contenders alternate over ROUNDS rounds and the median wall
time is kept. Targets: --version and --help ≤ 0.5 s, validate ≤ 1.5 s. The load average is reported:
these machines are shared, and a busy one slows every contender alike."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable

from benchmarks.common import ROOT, alternate, median

ROUNDS = 7
PYTHON = "python -c pass"
# What the `semmap` console script runs (works without the project installed, with ROOT on the path).
SEMMAP = [sys.executable, "-c", "import sys; from semmap_cli.main import main; sys.exit(main())"]
COMMANDS: dict[str, list[str]] = {
    PYTHON: [sys.executable, "-c", "pass"],
    "semmap --version": [*SEMMAP, "--version"],
    "semmap --help": [*SEMMAP, "--help"],
    "semmap validate example_data/home3": [*SEMMAP, "validate", "example_data/home3"],
}
TARGETS_S = {"semmap --version": 0.5, "semmap --help": 0.5, "semmap validate example_data/home3": 1.5}


def _process(argv: list[str]) -> Callable[[], object]:
    """Run `argv` from the repository root, output discarded; a failing command fails the benchmark."""
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    return lambda: subprocess.run(argv, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL)


def run() -> dict:
    load_before = os.getloadavg()[0]
    times = alternate({name: _process(argv) for name, argv in COMMANDS.items()}, ROUNDS)
    wall = {name: round(median(t.wall_s), 4) for name, t in times.items()}
    passed = {name: wall[name] <= target for name, target in TARGETS_S.items()}
    return {
        "name": "startup",
        "rounds": ROUNDS,
        "load_average": {"before": load_before, "after": os.getloadavg()[0]},
        "median_wall_s": wall,
        "over_python_s": {name: round(wall[name] - wall[PYTHON], 4) for name in TARGETS_S},
        "target_s": TARGETS_S,
        "pass": passed,
        "meets_target": all(passed.values()),
    }
