"""SIGTERM on dask workers and in `semmap run`: no C stack trace.

Importing pycolmap installs glog's failure handler, which answers SIGTERM with a native stack dump and
replaces the worker's own handling of it. A job queue or container runtime stopping a batch sends
SIGTERM to every process of the job, workers included. With the handler Python knew of put back (the
default action in a LocalCluster's worker, which then just ends; the graceful shutdown of a `dask
worker` process), the temporary folder of a stage a worker was writing is left, hidden, and removed by
the next run of that stage (pipelines/io/atomic.py).
"""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from pipelines.core.pycolmap_safe import restore_sigterm


class RestoreSigterm(WorkerPlugin):
    """Puts back, on each worker, the SIGTERM handler glog replaced (setup runs in the main thread)."""

    name = "semmap-restore-sigterm"

    def setup(self, worker: Any) -> None:
        restore_sigterm()
