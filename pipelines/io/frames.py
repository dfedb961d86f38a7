"""The frame loop every streaming stage runs, written once: progress start/advance/finish, broken frames
skipped with one warning format (docs/errors.md: `skipping frame N: path: problem`), the skipped share
the stage accepts (Scan.iter_frames' `max_skipped_share`), the time spent waiting for decoded frames,
frames/s and the "no usable frame" error.

    with FrameLoop(scan, progress, "floor plan", config["max_skipped_share"], strict=strict) as loop:
        for frame in loop.frames(rgb=False):
            builder.add_frame(frame)
    loop.require(builder.frames)
    st.counts.update({"frames": n, "skipped_frames": loop.skipped, ..., "fps": loop.fps(n)})
    loop.record(st.timings_s, st.warnings)

A stage may run several passes in one loop (refine-detections forward then backward): the progress bar,
the clock and the decode wait span all of them. The count and timing keys are the ones every stage's
manifest has always had (frames, skipped_frames, fps; frame_loop, decode_wait).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from types import TracebackType
from typing import TypeVar

from pipelines.errors import BadInputError, BrokenFrameError
from pipelines.io.parallel import bounded_map, default_workers
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Frame, Scan
from pipelines.io.stage import Progress

T = TypeVar("T")

NO_USABLE_FRAME = "no usable frame (every frame was broken)"


def skip_message(exc: BrokenFrameError) -> str:
    """The live warning of a skipped frame (docs/errors.md)."""
    return f"skipping frame {exc.frame}: {exc}"


class FrameLoop:
    """One stage's pass(es) over a scan's frames (see the module docstring); `total` is the progress
    bar's length (default: the scan's frames)."""

    def __init__(
        self,
        scan: Scan,
        progress: Progress,
        description: str,
        max_skipped_share: float,
        *,
        strict: bool = False,
        total: int | None = None,
    ):
        self.scan, self.progress, self.description = scan, progress, description
        self.max_skipped_share, self.strict = max_skipped_share, strict
        self.total = len(scan) if total is None else total
        self.decode_wait_s = 0.0
        self.loop_s = 0.0

    def __enter__(self) -> FrameLoop:
        self.progress.start(self.total, self.description)
        self._t0 = time.perf_counter()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.loop_s = time.perf_counter() - self._t0
        self.progress.finish()

    def frames(
        self, *, rgb: bool = False, depth: bool = True, indices: Sequence[int] | None = None
    ) -> Iterator[Frame]:
        """The scan's usable frames in order (all, or the rows `indices`); each advances the progress."""
        for frame, _ in self._timed(self._read(rgb, depth, indices), None):
            yield frame

    def frames_with(
        self,
        load: Callable[[int], T],
        *,
        rgb: bool = False,
        depth: bool = True,
        indices: Sequence[int] | None = None,
    ) -> Iterator[tuple[Frame, T]]:
        """As `frames`, each with `load(row)` computed ahead in a thread pool (bounded window, in order),
        e.g. a frame's detection masks; waiting for it counts as decode wait."""
        rows = list(range(len(self.scan))) if indices is None else list(indices)
        workers = default_workers()
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="semmap-prefetch") as pool:
            ahead = bounded_map(pool, lambda i: (i, load(i)), rows, 2 * workers)
            yield from self._timed(self._read(rgb, depth, rows), ahead)

    def _read(self, rgb: bool, depth: bool, indices: Sequence[int] | None) -> Iterator[Frame]:
        return self.scan.iter_frames(
            rgb=rgb,
            depth=depth,
            strict=self.strict,
            indices=indices,
            on_skip=lambda e: self.progress.warn(skip_message(e)),
            max_skipped_share=self.max_skipped_share,
        )

    def _timed(
        self, frames: Iterator[Frame], ahead: Iterator[Future[tuple[int, T]]] | None
    ) -> Iterator[tuple[Frame, T | None]]:
        """Frames (with their prefetched value when `ahead` is given), decode wait timed, progress on."""
        t_wait = time.perf_counter()
        for frame in frames:
            value = None
            if ahead is not None:
                for fut in ahead:  # skipped frames' values are dropped
                    i, value = fut.result()
                    if i == frame.index:
                        break
            self.decode_wait_s += time.perf_counter() - t_wait
            yield frame, value
            self.progress.advance()
            t_wait = time.perf_counter()

    @property
    def skipped(self) -> int:
        """Frames skipped as broken so far (the `skipped_frames` count)."""
        return len(self.scan.skipped)

    def fps(self, frames: int) -> float:
        """`frames` over the loop's wall time (the `fps` count)."""
        return round(frames / max(self.loop_s, 1e-9), 2)

    def require(self, used: int, need: int = 1, problem: str = NO_USABLE_FRAME) -> None:
        """BadInputError naming frames.parquet when fewer than `need` frames were usable."""
        if used < need:
            raise BadInputError(self.scan.root / FRAMES_PARQUET, problem)

    def record(self, timings: dict[str, float], warnings: list[str], *, decode_wait: bool = True) -> None:
        """The loop's timings (`frame_loop`, and `decode_wait` where the stage reports it) and one
        manifest warning per skipped frame."""
        timings["frame_loop"] = round(self.loop_s, 4)
        if decode_wait:
            timings["decode_wait"] = round(self.decode_wait_s, 4)
        warnings.extend(skipped_warnings(self.scan))


def skipped_warnings(scan: Scan) -> list[str]:
    """The manifest's warning for each frame a pass over `scan` skipped."""
    return [f"skipped frame {s.frame}: {s.path}: {s.problem}" for s in scan.skipped]


def tick(timings: dict[str, float], step: str, t0: float) -> float:
    """Add the time since `t0` to `timings[step]` (a defaultdict(float) or a dict holding the step);
    returns now, the next step's t0."""
    t1 = time.perf_counter()
    timings[step] += t1 - t0
    return t1
