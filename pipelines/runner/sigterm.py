"""Python's SIGTERM handler back after a pycolmap import (worker_signals.py says why): without it, a
SIGTERM ends `semmap run` or a worker with glog's native stack dump instead of the clean unwinding of
semmap_cli/ui.py."""

from __future__ import annotations

import signal
import threading


def restore_sigterm() -> None:
    """Put back the SIGTERM handler Python knew of (glog's, installed by the first pycolmap import,
    replaced it); only the main thread may set handlers, and elsewhere there is none of ours to keep."""
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGTERM)  # Python's record, untouched by glog's sigaction
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
