"""The Parquet history of batch runs: one row per (run, scan, stage, metric), appended atomically.

Schema (docs/artifacts.md): run_id, time (UTC, the run's start), git_revision of semmap, scan, stage,
metric, value, config_fingerprint (the stage's configuration with everything it follows), error
(the scan's one-line error on its `run/failed` row, else null), out (the scan's output folder, absolute,
where `semmap report` finds its pictures; null in histories written before it was recorded).
"""

from __future__ import annotations

import os
import subprocess
import uuid
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.errors import BadInputError
from pipelines.io.parquet import read_table
from pipelines.runner.run import RUN_STAGE, ScanRun

SCHEMA = pa.schema(
    [
        ("run_id", pa.string()),
        ("time", pa.timestamp("us", tz="UTC")),
        ("git_revision", pa.string()),
        ("scan", pa.string()),
        ("stage", pa.string()),
        ("metric", pa.string()),
        ("value", pa.float64()),
        ("config_fingerprint", pa.string()),
        ("error", pa.string()),
        ("out", pa.string()),
    ]
)
_OPTIONAL = ("out",)  # columns an older history may lack: read as null
_SOURCE_ROOT = Path(__file__).resolve().parents[2]


def new_run_id(now: datetime) -> str:
    """A sortable, unique run id: the start time and a random suffix."""
    return f"{now:%Y%m%dT%H%M%SZ}-{uuid.uuid4().hex[:6]}"


def git_revision(root: Path = _SOURCE_ROOT) -> str:
    """The commit semmap runs from, `+dirty` with uncommitted changes to tracked files; `unknown`
    outside a git checkout (an installed wheel)."""
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{rev}+dirty" if dirty else rev


def run_rows(run_id: str, time: datetime, revision: str, results: Iterable[ScanRun]) -> pa.Table:
    """The history rows of one run: every metric of every scan, and per scan `run/failed` (0 or 1,
    with the error) and `run/time_s`."""
    rows = []
    for r in results:
        base = {"run_id": run_id, "time": time, "git_revision": revision, "scan": r.scan,
                "out": str(Path(r.out).resolve())}  # fmt: skip
        for stage, metric, value, fp in r.metrics:
            rows.append({**base, "stage": stage, "metric": metric, "value": value, "config_fingerprint": fp})
        summary = {**base, "stage": RUN_STAGE, "config_fingerprint": None}
        rows.append({**summary, "metric": "failed", "value": float(not r.ok), "error": r.error})
        rows.append({**summary, "metric": "time_s", "value": r.time_s})
    return pa.Table.from_pylist(rows, schema=SCHEMA)


def read_history(path: str | Path) -> pa.Table:
    """The whole history; BadInputError naming the file when it is not one."""
    path = Path(path)
    table = read_table(
        path, missing="missing (a history is written by `semmap batch`)", unreadable="not a Parquet file"
    )
    for name in _OPTIONAL:
        if name not in table.column_names:
            table = table.append_column(name, pa.nulls(len(table), SCHEMA.field(name).type))
    missing = [n for n in SCHEMA.names if n not in table.column_names]
    if missing:
        raise BadInputError(path, f"not a semmap history (no column {missing[0]!r})")
    try:
        return table.select(SCHEMA.names).cast(SCHEMA)
    except (pa.ArrowException, ValueError) as exc:
        raise BadInputError(path, f"not a semmap history ({str(exc).splitlines()[0]})") from None


def append_history(path: str | Path, rows: pa.Table) -> None:
    """Append rows to the history (created when missing): written to a hidden sibling and renamed over
    the old file, so a crash leaves the old history or the new one, never a torn one."""
    path = Path(path)
    table = pa.concat_tables([read_history(path), rows]) if path.exists() else rows
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def now_utc() -> datetime:
    return datetime.now(UTC)
