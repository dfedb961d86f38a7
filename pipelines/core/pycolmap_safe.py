"""pycolmap, imported so that SIGTERM keeps Python's handling.

pycolmap's first import installs glog's failure signal handler, which answers SIGTERM with a native
stack dump ("*** Aborted at …") and bypasses the handler Python had set — the CLI's, which ends a
stage like Ctrl-C (exit 143, nothing half-written). The CLI imports pycolmap lazily, inside the
commands that need it, so the import comes after that handler: every module of ours imports pycolmap
from here, and the handler Python knew of is put back right after. Dask workers call
`restore_sigterm` from their plugin (pipelines/runner/worker_signals.py), in their main thread.
"""

from __future__ import annotations

import signal
import threading

import pycolmap


def restore_sigterm() -> None:
    """Put back the SIGTERM handler Python knew of (glog's replaced it at the first pycolmap import);
    only the main thread may set handlers, and elsewhere there is none of ours to keep."""
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGTERM)  # Python's record, untouched by glog's sigaction
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


restore_sigterm()

__all__ = ["pycolmap", "restore_sigterm"]
