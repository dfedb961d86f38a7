"""A batch run: every scan through the pipeline on an executor, then one append to the history."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from pipelines.errors import ConfigError
from pipelines.runner.batch_file import Batch
from pipelines.runner.executors import EXECUTORS, OnDone, run_dask, run_local
from pipelines.runner.history import append_history, git_revision, new_run_id, now_utc, run_rows
from pipelines.runner.run import Notify, ScanRun


@dataclass
class BatchRun:
    run_id: str
    time: datetime
    git_revision: str
    results: list[ScanRun]

    @property
    def failed(self) -> list[ScanRun]:
        return [r for r in self.results if not r.ok]


def run_batch(
    batch: Batch,
    executor: str = "dask",
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    force: bool = False,
    strict: bool = False,
    notify: Notify | None = None,
    on_done: OnDone | None = None,
) -> BatchRun:
    """Run the batch and append its rows to the history; scans whose stages are up to date are only
    re-read (a rerun resumes), so an interrupted batch rerun gives the history an uninterrupted one
    would have."""
    if executor not in EXECUTORS:
        raise ConfigError("--executor", f"unknown executor {executor!r} (valid: {', '.join(EXECUTORS)})")
    notify = notify or (lambda *_: None)
    on_done = on_done or (lambda _: None)
    start, revision = now_utc(), git_revision()
    run_id = new_run_id(start)
    if executor == "local":
        results = run_local(batch, force=force, strict=strict, notify=notify, on_done=on_done)
    else:
        results = run_dask(
            batch,
            scheduler=scheduler,
            workers=workers,
            force=force,
            strict=strict,
            notify=notify,
            on_done=on_done,
        )
    append_history(batch.history, run_rows(run_id, start, revision, results))
    return BatchRun(run_id, start, revision, results)
