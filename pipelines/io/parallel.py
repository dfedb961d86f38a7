"""Ordered, bounded parallel map: decode ahead in threads without holding a whole sequence in memory."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def bounded_map(pool: ThreadPoolExecutor, fn: Callable[[T], R], items: Iterable[T],
                window: int) -> Iterator[Future[R]]:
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
