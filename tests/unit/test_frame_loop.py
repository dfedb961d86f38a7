"""The frame loop every streaming stage runs (pipelines/io/frames.py): progress, skipped-frame warnings in
one format, prefetched values in step with the frames, the skipped share, the counts and timings."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.errors import BadInputError
from pipelines.io.frames import NO_USABLE_FRAME, FrameLoop
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from tests.badinput.helpers import truncate
from tests.factories import make_scan


class Recorder:
    """A Progress that keeps what it was told."""

    def __init__(self) -> None:
        self.events: list[tuple] = []

    def start(self, total: int | None, description: str) -> None:
        self.events.append(("start", total, description))

    def advance(self, n: int = 1) -> None:
        self.events.append(("advance", n))

    def warn(self, message: str) -> None:
        self.events.append(("warn", message))

    def finish(self) -> None:
        self.events.append(("finish",))


@pytest.fixture
def broken(tmp_path: Path) -> tuple[Scan, Path]:
    """An 8-frame scan whose frame row 2 has a truncated depth image."""
    root = make_scan(tmp_path / "s")
    scan = Scan.open(root)
    bad = truncate(scan.root / scan.depth_paths[2])
    return Scan.open(root), bad


def test_one_pass_reports_progress_warnings_counts_and_timings(broken: tuple[Scan, Path]) -> None:
    scan, bad = broken
    progress = Recorder()
    with FrameLoop(scan, progress, "test", 0.5) as loop:
        rows = [f.index for f in loop.frames()]
    assert rows == [0, 1, 3, 4, 5, 6, 7]
    assert progress.events[0] == ("start", 8, "test") and progress.events[-1] == ("finish",)
    assert sum(1 for e in progress.events if e[0] == "advance") == 7
    frame = int(scan.frame_ids[2])
    (warning,) = [e[1] for e in progress.events if e[0] == "warn"]
    assert warning.startswith(f"skipping frame {frame}: {bad}: ")  # docs/errors.md
    assert loop.skipped == 1 and loop.fps(7) > 0
    timings: dict[str, float] = {}
    warnings: list[str] = []
    loop.record(timings, warnings)
    assert (
        set(timings) == {"frame_loop", "decode_wait"} and 0 <= timings["decode_wait"] <= timings["frame_loop"]
    )
    assert warnings == [f"skipped frame {frame}: {bad}: {scan.skipped[0].problem}"]


def test_prefetched_values_stay_with_their_frames_and_passes_share_one_bar(
    broken: tuple[Scan, Path],
) -> None:
    scan, _ = broken
    progress = Recorder()
    with FrameLoop(scan, progress, "two passes", 0.5, total=16) as loop:
        forward = [(f.index, v) for f, v in loop.frames_with(lambda i: i * 10)]
        backward = [f.index for f in loop.frames(indices=range(7, -1, -1))]
    assert forward == [(i, 10 * i) for i in (0, 1, 3, 4, 5, 6, 7)]
    assert backward == [7, 6, 5, 4, 3, 1, 0]
    assert [e for e in progress.events if e[0] in ("start", "finish")] == [
        ("start", 16, "two passes"),
        ("finish",),
    ]


def test_too_many_skipped_frames_and_no_usable_frame_are_errors(broken: tuple[Scan, Path]) -> None:
    scan, _ = broken
    with (
        pytest.raises(BadInputError, match=r"max_skipped_share 0\.1"),
        FrameLoop(scan, Recorder(), "x", 0.1) as loop,
    ):
        list(loop.frames())
    with pytest.raises(BadInputError) as err:
        loop.require(0)
    assert str(err.value) == f"{scan.root / FRAMES_PARQUET}: {NO_USABLE_FRAME}"
    loop.require(2, need=2)
