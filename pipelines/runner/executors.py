"""Where a batch's scans run: `local` (one after another in this process) or `dask` (one task per scan on
dask.distributed: a LocalCluster of worker processes, or an existing scheduler, so a user's cluster,
Kubernetes or job queue runs it unchanged).

A scan's failure is its own ScanRun (run_scan never raises for one); a worker that dies has its task
re-run elsewhere by the scheduler, and a task that still cannot finish becomes a failed ScanRun.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable
from pathlib import Path

from pipelines.errors import BadInputError
from pipelines.runner.batch_file import Batch
from pipelines.runner.pipeline_file import Pipeline
from pipelines.runner.run import Notify, ScanRun, run_scan

EXECUTORS = ("local", "dask")
OnDone = Callable[[ScanRun], None]
_CONNECT_TIMEOUT_S = 20


def default_workers() -> int:
    """One worker process per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def run_local(batch: Batch, *, force: bool, strict: bool, notify: Notify, on_done: OnDone) -> list[ScanRun]:
    """The scans one after another in this process."""
    results = []
    for name, source in batch.scans.items():
        results.append(
            run_scan(
                batch.pipeline, name, source, batch.out_dir(name), force=force, strict=strict, notify=notify
            )
        )
        on_done(results[-1])
    return results


def _scan_task(
    pipeline: Pipeline, name: str, source: Path, out: Path, force: bool, strict: bool, topic: str
) -> ScanRun:
    """One scan on a dask worker; stage changes go back to the client as worker events on `topic`."""
    from distributed import get_worker

    worker = get_worker()
    notify: Notify = lambda scan, stage, state: worker.log_event(topic, [scan, stage, state])  # noqa: E731
    return run_scan(pipeline, name, source, out, force=force, strict=strict, notify=notify)


def run_dask(
    batch: Batch,
    *,
    scheduler: str | None,
    workers: int | None,
    force: bool,
    strict: bool,
    notify: Notify,
    on_done: OnDone,
) -> list[ScanRun]:
    """The scans as dask tasks, on `scheduler` (tcp://HOST:8786) or a LocalCluster of `workers`."""
    from distributed import Client, LocalCluster, as_completed

    from pipelines.runner.worker_signals import RestoreSigterm

    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: never clash with a dashboard already running
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        cluster = None
        try:
            client = Client(scheduler, timeout=_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BadInputError(scheduler, f"cannot reach the dask scheduler ({exc})") from None
    tag = uuid.uuid4().hex[:8]
    topic = f"semmap-batch-{tag}"
    try:
        client.register_plugin(RestoreSigterm())
        client.subscribe_topic(topic, lambda event: notify(*event[1]))
        futures = {
            client.submit(
                _scan_task, batch.pipeline, name, source, batch.out_dir(name), force, strict, topic,
                key=f"semmap-scan-{name}-{tag}", pure=False,
            ): (name, source)
            for name, source in batch.scans.items()
        }  # fmt: skip
        results = []
        for future in as_completed(futures):
            name, source = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # the task could not finish (e.g. its workers kept dying)
                result = ScanRun(name, str(source), str(batch.out_dir(name)), exit_code=1)
                result.error = f"worker: {type(exc).__name__}: {exc}"
            results.append(result)
            on_done(result)
        order = list(batch.scans)
        return sorted(results, key=lambda r: order.index(r.scan))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
