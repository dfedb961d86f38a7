"""A stage ended by SIGTERM or SIGKILL, and an output folder that cannot be written.

SIGTERM (cron, `timeout`) must end a stage like Ctrl-C: exit code 143, one line, no temporary folder
left, no stack dump. What SIGKILL leaves is removed by the next run of that stage, unless its writer
is still alive. An OUT that is a file, lies under a file or on a file system that refuses writes is
bad input (exit 2) naming OUT, never an internal error.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipelines.io.artifacts import read_manifest
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.integration.runner_scans import write_batch

SEMMAP = Path(sys.executable).parent / "semmap"


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic scan whose floor plan takes a few seconds: long enough to be stopped mid-loop."""
    root = tmp_path_factory.mktemp("signals") / "scan"
    result = run_cli("synth", root, "--preset", "tiny", "--frames", "120", "-q")
    assert result.exit_code == 0, result.output
    return root


def _start(*args: str | Path, session: bool = False) -> subprocess.Popen[str]:
    """`semmap ARGS` in a child process (PYTHONPATH and the rest of the environment inherited); with
    `session`, in a process group of its own, as a job queue runs it."""
    return subprocess.Popen(
        [str(SEMMAP), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=session,
    )


def _wait_for_tmp(proc: subprocess.Popen[str], parent: Path, timeout_s: float = 120) -> Path:
    """The stage's temporary folder once the child has created it (it is then inside its frame loop)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = sorted(parent.glob(".floorplan.tmp-*")) if parent.is_dir() else []
        if found:
            return found[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"no temporary folder under {parent} after {timeout_s} s")


def test_sigterm_to_a_whole_batch_job_prints_one_line_and_no_worker_stack(scan: Path, tmp_path: Path) -> None:
    """A job queue stops a job by signalling all its processes: the dask workers as well (pycolmap's glog
    would answer with a native stack dump); what they were writing goes with the next run."""
    batch = write_batch(tmp_path, f'["{scan}"]', 'name = "t"\nstages = ["floorplan"]\n')
    proc = _start("batch", batch, "--workers", "1", session=True)
    _wait_for_tmp(proc, tmp_path / "out" / scan.name)
    os.killpg(proc.pid, signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, (proc.returncode, stderr)
    assert stderr.splitlines() == ["error: terminated; nothing was written"], stderr
    rerun = run_cli("batch", batch, "--executor", "local", "-q")
    assert rerun.exit_code == 0, rerun.output
    assert [p for p in (tmp_path / "out").rglob(".*") if p.is_dir()] == []


def _dead_pid() -> int:
    """The pid of a process that has exited."""
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


@pytest.mark.parametrize("command", ["floorplan", "run"])
def test_sigterm_ends_a_stage_like_ctrl_c(command: str, scan: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    if command == "run":
        pipeline = tmp_path / "pipeline.toml"
        pipeline.write_text('name = "t"\nstages = ["floorplan", "eval-floorplan"]\n')
        proc = _start("run", pipeline, scan, out)
    else:
        proc = _start("floorplan", scan, out)
    _wait_for_tmp(proc, out)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, (proc.returncode, stderr)
    assert stderr.splitlines() == ["error: terminated; nothing was written"], stderr
    assert stdout == ""
    assert not out.exists()  # the temporary folder and OUT, which the stage had created, are gone


def test_sigkill_leftovers_are_removed_by_the_next_run(scan: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _start("floorplan", scan, out)
    tmp = _wait_for_tmp(proc, out)
    proc.kill()
    proc.wait(timeout=60)
    assert tmp.is_dir() and tmp.name.startswith(f".floorplan.tmp-{proc.pid}-")
    dead, live = _dead_pid(), os.getpid()
    stale = [out / f".floorplan.old-{dead}-0123abcd", out / f".floorplan.tmp-{dead}-89abcdef"]
    kept = [out / f".floorplan.tmp-{live}-0123abcd", out / f".floorplan.old-{live}-0123abcd"]
    other = out / f".objects.tmp-{dead}-0123abcd"  # another stage's: only its own next run cleans it
    for d in [*stale, *kept, other]:
        d.mkdir()
    result = run_cli("floorplan", scan, out, "-q")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(["floorplan", *(d.name for d in kept), other.name])
    assert read_manifest(out / "floorplan") is not None


def test_an_up_to_date_run_also_removes_leftovers(scan: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run_cli("floorplan", scan, out, "-q").exit_code == 0
    stale = out / f".floorplan.old-{_dead_pid()}-0123abcd"
    stale.mkdir()
    result = run_cli("floorplan", scan, out, "--json")
    assert result.exit_code == 0 and '"skipped": true' in result.stdout
    assert sorted(p.name for p in out.iterdir()) == ["floorplan"]


def _out_is_a_file(tmp_path: Path) -> tuple[Path, str]:
    out = tmp_path / "out.txt"
    out.write_text("not a folder")
    return out, "is a file, not a folder (cannot write floorplan into it)"


def _out_under_a_file(tmp_path: Path) -> tuple[Path, str]:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("not a folder")
    return blocker / "out", f"cannot be created: {blocker} is a file, not a folder"


def _out_in_proc(tmp_path: Path) -> tuple[Path, str]:
    return Path("/proc") / f"semmap-test-{tmp_path.name}" / "out", "cannot write floorplan here: "


def _out_in_sys(tmp_path: Path) -> tuple[Path, str]:
    # sysfs refuses new folders even to root: EPERM, or EROFS where it is mounted read-only
    return Path("/sys") / f"semmap-test-{tmp_path.name}", "cannot write floorplan here: "


@pytest.mark.parametrize("where", [_out_is_a_file, _out_under_a_file, _out_in_proc, _out_in_sys])
def test_unwritable_out_is_bad_input_naming_it(where, scan: Path, tmp_path: Path) -> None:
    out, problem = where(tmp_path)
    top = Path(*out.parts[:2])
    if not top.is_dir():
        pytest.skip(f"{top} does not exist here")
    before = snapshot(tmp_path)
    line = assert_one_line_error(run_cli("floorplan", scan, out), out, problem)
    assert line.startswith(f"error: {out}: "), line
    assert "internal error" not in line
    assert snapshot(tmp_path) == before and not out.is_dir()


def test_unwritable_scan_destination_is_bad_input(tmp_path: Path) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("not a folder")
    dst = blocker / "scan"
    assert_one_line_error(
        run_cli("synth", dst, "--preset", "tiny", "--frames", "2"),
        blocker,
        "is a file, not a folder (cannot write scan into it)",
    )
