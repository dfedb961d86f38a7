"""pycolmap, imported so that SIGTERM keeps Python's handling.

pycolmap's first import installs glog's failure signal handler, which answers SIGTERM with a native
stack dump ("*** Aborted at …") and bypasses the handler Python had set — the CLI's, which ends a
stage like Ctrl-C (exit 143, nothing half-written). The CLI imports pycolmap lazily, inside the
commands that need it, so the import comes after that handler: every module of ours imports pycolmap
from here, and the handler Python knew of is put back right after. (Dask workers import it in worker
threads, where signals cannot be set: pipelines/runner/worker_signals.py restores theirs.)
"""

from __future__ import annotations

import signal
import threading

_before = signal.getsignal(signal.SIGTERM)  # Python's record, which glog's sigaction does not touch

import pycolmap  # noqa: E402

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGTERM, signal.SIG_DFL if _before is None else _before)

__all__ = ["pycolmap"]
