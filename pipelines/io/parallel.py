"""Ordered, bounded parallel map: decode ahead in threads without holding a whole sequence in memory."""

from __future__ import annotations

import ctypes
import functools
import os
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


# glibc mallopt parameters, and the values keep_frame_memory sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_BYTES = 32 << 20  # the largest glibc accepts
_TRIM_THRESHOLD_BYTES = 256 << 20


@functools.cache
def keep_frame_memory() -> bool:
    """Let glibc reuse freed frame buffers instead of unmapping them; True where it took effect.

    A decoded frame is a few blocks of about a megabyte (RGB, uint16 and float32 depth). glibc serves
    such blocks with mmap and unmaps them when freed, so every frame paid about 1 ms of page faults
    zero-filling fresh pages (a quarter of its decode time, measured on 640×480 7-Scenes frames).
    Serving them from the heap, and keeping up to 256 MiB of freed heap, removes that cost. Off glibc
    (or without mallopt) nothing changes.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES)
    )


def default_workers() -> int:
    """Decode threads when the caller does not say: one per core, at most 4 (decoding is I/O-bound beyond)."""
    return min(4, os.cpu_count() or 1)


def bounded_map(
    pool: ThreadPoolExecutor, fn: Callable[[T], R], items: Iterable[T], window: int
) -> Iterator[Future[R]]:
    """Yield the futures of fn(item) in input order, with at most `window` of them alive at a time.

    "Alive" counts the future the caller holds: the next item is submitted only when the caller
    asks for the next future, so at most `window` results exist at once. The caller calls .result()
    on each (so exceptions surface in order); closing the generator early cancels what was not started.
    """
    pending: deque[Future[R]] = deque()
    it = iter(items)
    try:
        for item in it:
            pending.append(pool.submit(fn, item))
            if len(pending) >= window:
                break
        while pending:
            yield pending.popleft()
            nxt = next(it, _END)
            if nxt is not _END:
                pending.append(pool.submit(fn, nxt))
    finally:
        for fut in pending:
            fut.cancel()


_END = object()
