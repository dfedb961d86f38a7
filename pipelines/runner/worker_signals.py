"""SIGTERM on dask workers: end the process silently, never with a C stack trace.

Importing pycolmap installs glog's failure handler, which answers SIGTERM with a native stack dump. A
job queue or container runtime stopping a batch sends SIGTERM to every process of the job, workers
included; with the default action back, a worker just ends, and the temporary folder of the stage it
was writing is removed by the next run of that stage (pipelines/io/atomic.py).
"""

from __future__ import annotations

import signal
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin


class DefaultSigterm(WorkerPlugin):
    """Restores SIGTERM's default action on each worker (its setup runs in the worker's main thread)."""

    name = "semmap-default-sigterm"

    def setup(self, worker: Any) -> None:
        import pycolmap  # noqa: F401  glog installs its handler once, at the first import: reset after it

        signal.signal(signal.SIGTERM, signal.SIG_DFL)
