"""`semmap --help`, `--version` and every command's start-up import no stage code: building the command
tree must not load the heavy libraries (the start-up time itself is measured by benchmarks/bench_startup.py,
not asserted here)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT

HEAVY = ("open3d", "pycolmap", "onnxruntime", "torch", "scipy", "pandas", "matplotlib", "cv2", "distributed")
PROBE = f"""
import json, sys
from semmap_cli.main import cli
if sys.argv[1:]:
    try:
        cli(sys.argv[1:], prog_name="semmap")
    except SystemExit:
        pass
print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))
"""


@pytest.mark.parametrize("args", [[], ["--help"], ["--version"]], ids=["import", "--help", "--version"])
def test_cli_start_imports_no_heavy_library(args: list[str]) -> None:
    """In a fresh interpreter (this one may have loaded anything): import semmap_cli.main, run `args`."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *args], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []
