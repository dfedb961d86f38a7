"""Scan.open / iter_frames: order, decoded values, broken-frame skipping, strict mode, bounded prefetch."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import make_T, so3_exp
from pipelines.errors import BadInputError, BrokenFrameError
from pipelines.io.parallel import bounded_map
from pipelines.io.scan_format import FRAMES_PARQUET, ScanMeta
from pipelines.io.scan_reader import Frame, Scan
from pipelines.io.scan_writer import ScanWriter
from tests.badinput.helpers import edit_rows, set_row, truncate

W, H, N = 40, 30, 9
DEPTH_SCALE = 1000.0


class Written:
    """The arrays a scan was written from, to compare the reader's output with."""

    def __init__(self, root: Path):
        rng = np.random.default_rng(7)
        self.frame_ids = [10 * i + 3 for i in range(N)]  # not 0..N-1: frame id ≠ row index
        self.timestamps = [0.5 + i / 15.0 for i in range(N)]
        self.poses = [make_T(so3_exp(rng.normal(size=3)), rng.normal(size=3)) for _ in range(N)]
        self.rgbs = [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(N)]
        self.depths = [rng.uniform(0.3, 6.0, (H, W)).astype(np.float32) for _ in range(N)]
        for d in self.depths:
            d[:3] = 0.0  # invalid rows
            d[3, :5] = np.nan
        self.covs = [np.diag(rng.uniform(1e-5, 1e-3, 6)) if i % 2 else None for i in range(N)]
        camera = PinholeCamera(W, H, 35.0, 36.0, 19.5, 14.5, DEPTH_SCALE)
        with ScanWriter(root, ScanMeta("written", camera), rgb_ext=".png") as w:
            for i in range(N):
                w.add_frame(
                    self.frame_ids[i],
                    self.timestamps[i],
                    self.poses[i],
                    rgb=self.rgbs[i],
                    depth_m=self.depths[i],
                    pose_cov=self.covs[i],
                )
        self.root = root


@pytest.fixture
def written(tmp_path: Path) -> Written:
    return Written(tmp_path / "scan")


def test_open_reads_the_table(written: Written) -> None:
    scan = Scan.open(written.root)
    assert len(scan) == N
    assert scan.frame_ids.tolist() == written.frame_ids
    np.testing.assert_array_equal(scan.timestamps, written.timestamps)
    np.testing.assert_array_equal(scan.poses, np.stack(written.poses))
    assert scan.has_depth and scan.has_pose_cov
    assert (scan.camera.fx, scan.camera.fy) == (35.0, 36.0)


def test_frames_decode_to_the_written_arrays(written: Written) -> None:
    frames = list(Scan.open(written.root).iter_frames())
    assert [f.index for f in frames] == list(range(N))
    assert [f.frame for f in frames] == written.frame_ids
    for f, rgb, depth, T, cov, ts in zip(
        frames, written.rgbs, written.depths, written.poses, written.covs, written.timestamps, strict=True
    ):
        np.testing.assert_array_equal(f.rgb, rgb)  # PNG is lossless and channels stay RGB
        assert f.depth.dtype == np.float32 and f.depth.shape == (H, W)
        valid = np.isfinite(depth) & (depth > 0)
        np.testing.assert_array_equal(f.depth > 0, valid)
        np.testing.assert_allclose(f.depth[valid], depth[valid], atol=0.5 / DEPTH_SCALE + 1e-6)
        np.testing.assert_array_equal(f.T_world_cam, T)
        assert f.timestamp == ts
        if cov is None:
            assert f.pose_cov is None
        else:
            np.testing.assert_array_equal(f.pose_cov, cov)


def test_order_follows_indices_and_options(written: Written) -> None:
    scan = Scan.open(written.root)
    picked = list(scan.iter_frames(indices=[6, 1, 4], depth=False, workers=3, prefetch=2))
    assert [f.index for f in picked] == [6, 1, 4]
    assert all(f.depth is None and f.rgb is not None for f in picked)
    poses_only = list(scan.iter_frames(rgb=False, depth=False))
    assert all(f.rgb is None and f.depth is None for f in poses_only)


def _break(written: Written) -> dict[int, tuple[str, str]]:
    """Break rows 2 (truncated rgb) and 5 (NaN pose); return frame id → (path, problem) expected."""
    rgb = truncate(written.root / "rgb" / f"{written.frame_ids[2]:06d}.png")
    edit_rows(set_row(5, T_world_cam=[float("nan")] * 16))(written.root)
    return {
        written.frame_ids[2]: (str(rgb), "unreadable or truncated image"),
        written.frame_ids[5]: (
            f"{written.root / FRAMES_PARQUET} (frame {written.frame_ids[5]})",
            "pose has NaN or infinite values",
        ),
    }


def test_broken_frames_are_skipped_and_recorded(written: Written) -> None:
    expected = _break(written)
    scan = Scan.open(written.root)
    seen: list[BrokenFrameError] = []
    frames = list(scan.iter_frames(on_skip=seen.append))
    assert [f.index for f in frames] == [0, 1, 3, 4, 6, 7, 8]
    assert {e.frame: (e.path, e.problem) for e in seen} == expected
    assert {s.frame: (s.path, s.problem) for s in scan.skipped} == expected


def test_strict_raises_at_the_first_broken_frame(written: Written) -> None:
    _break(written)
    got: list[int] = []
    with pytest.raises(BrokenFrameError) as err:
        got.extend(f.index for f in Scan.open(written.root).iter_frames(strict=True))
    assert got == [0, 1]
    assert err.value.frame == written.frame_ids[2]
    assert err.value.path.endswith(f"{written.frame_ids[2]:06d}.png")
    assert err.value.exit_code == 2


def test_iter_frames_loads_at_most_prefetch_ahead(written: Written) -> None:
    scan = Scan.open(written.root)
    loaded: list[int] = []
    original = scan.load_frame

    def counting(i: int, rgb: bool = True, depth: bool = True) -> Frame:
        loaded.append(i)
        return original(i, rgb, depth)

    scan.load_frame = counting  # type: ignore[method-assign]
    for k, _ in enumerate(scan.iter_frames(workers=2, prefetch=3)):
        assert len(loaded) <= k + 3
    assert sorted(loaded) == list(range(N))


class CountingPool(ThreadPoolExecutor):
    """A thread pool that counts the tasks submitted to it."""

    def __init__(self, workers: int):
        super().__init__(workers)
        self.submitted = 0

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)


def _jittered(i: int) -> int:
    time.sleep(0.002 * (i % 3))
    return i * i


@pytest.mark.parametrize(("window", "items"), [(1, 5), (4, 30), (8, 3)])
def test_bounded_map_keeps_order_and_at_most_window_in_flight(window: int, items: int) -> None:
    with CountingPool(4) as pool:
        results = []
        for handed_out, fut in enumerate(bounded_map(pool, _jittered, range(items), window)):
            in_flight = pool.submitted - handed_out  # the one just received and those queued behind it
            assert in_flight == min(window, items - handed_out)
            results.append(fut.result())
    assert results == [i * i for i in range(items)]


def test_bounded_map_surfaces_errors_in_order() -> None:
    def fail_on_three(i: int) -> int:
        if i == 3:
            raise ValueError("three")
        return i

    got = []
    with ThreadPoolExecutor(2) as pool, pytest.raises(ValueError, match="three"):
        for fut in bounded_map(pool, fail_on_three, range(10), 4):
            got.append(fut.result())
    assert got == [0, 1, 2]


def test_closing_bounded_map_early_cancels_the_rest() -> None:
    gate = threading.Event()
    started: list[int] = []

    def wait(i: int) -> int:
        started.append(i)
        gate.wait(5)
        return i

    with ThreadPoolExecutor(1) as pool:
        gen: Iterator[Future[int]] = bounded_map(pool, wait, range(100), 5)
        first = next(gen)
        gen.close()
        gate.set()
        assert first.result() == 0
    assert started == [0], "queued futures were cancelled, not run"


# -- max_skipped_share: N = 9 frames, ids 3, 13, 23, …


def _file(written: Written, column: str, row: int) -> Path:
    return written.root / column / f"{written.frame_ids[row]:06d}.png"


def _share_error(
    written: Written, n: int, share: float, row: int, path: Path, problem: str, *, partial: bool
) -> str:
    first = f"first: frame {written.frame_ids[row]}: {path}: {problem}"
    counts = f"{'at least ' if partial else ''}{n} of {N} frames are missing or broken"
    return f"{written.root / FRAMES_PARQUET}: {counts} (more than max_skipped_share {share:g}); {first}"


def _read(scan: Scan, **options: Any) -> tuple[list[int], BadInputError | None]:
    """The rows a pass yields before it ends or fails, and its BadInputError (None when it ends)."""
    rows: list[int] = []
    try:
        rows.extend(f.index for f in scan.iter_frames(**options))
    except BadInputError as exc:
        return rows, exc
    return rows, None


def test_too_many_missing_files_fail_before_reading(written: Written) -> None:
    """5 of 9 depth files gone: more than half, found by their absence before any frame is decoded."""
    for row in (1, 2, 4, 6, 8):
        _file(written, "depth", row).unlink()
    scan = Scan.open(written.root)
    rows, err = _read(scan, rgb=False)
    assert rows == [] and type(err) is BadInputError
    assert str(err) == _share_error(written, 5, 0.5, 1, _file(written, "depth", 1), "missing", partial=False)
    assert scan.skipped == []
    rows, err = _read(scan, rgb=False, max_skipped_share=0.6)  # 5 ≤ 0.6 × 9: the pass goes on
    assert (rows, err) == ([0, 3, 5, 7], None)
    assert [s.frame for s in scan.skipped] == [written.frame_ids[r] for r in (1, 2, 4, 6, 8)]
    assert _read(Scan.open(written.root), depth=False) == (list(range(N)), None)  # depth not read


def test_too_many_broken_frames_stop_the_pass_once_certain(written: Written) -> None:
    """Truncated colour images (found only by decoding) in rows 0–4: the fifth decides it, rows 5–8
    are never yielded and the count is a lower bound."""
    for row in range(5):
        truncate(_file(written, "rgb", row))
    rows, err = _read(Scan.open(written.root), depth=False)
    first = _file(written, "rgb", 0)
    assert rows == [] and str(err) == _share_error(
        written, 5, 0.5, 0, first, "unreadable or truncated image", partial=True
    )
    assert _read(Scan.open(written.root), depth=False, max_skipped_share=None) == ([5, 6, 7, 8], None)


def test_the_last_frames_decide_with_the_exact_count(written: Written) -> None:
    for row in range(4, N):
        truncate(_file(written, "rgb", row))
    rows, err = _read(Scan.open(written.root), depth=False)
    assert rows == [0, 1, 2, 3]
    assert str(err) == _share_error(
        written, 5, 0.5, 4, _file(written, "rgb", 4), "unreadable or truncated image", partial=False
    )


def test_the_share_applies_to_the_frames_read(written: Written) -> None:
    """With indices, the share is of those frames; strict still raises the first broken frame."""
    _file(written, "rgb", 1).unlink()
    _file(written, "rgb", 2).unlink()
    rows, err = _read(Scan.open(written.root), indices=[1, 2, 3])
    assert rows == [] and "2 of 3 frames are missing or broken" in str(err)
    assert _read(Scan.open(written.root)) == ([0, *range(3, N)], None)  # 2 of 9
    with pytest.raises(BrokenFrameError):
        list(Scan.open(written.root).iter_frames(indices=[1, 2, 3], strict=True))
    rows, err = _read(Scan.open(written.root), max_skipped_share=0.0)
    assert rows == [] and "2 of 9 frames" in str(err)


@pytest.mark.parametrize("column", ["rgb", "depth"])
@pytest.mark.parametrize(
    "stored", ["/etc/passwd", "../x.png", "rgb/../../x.png", "C:\\x.png", "\\\\host\\x.png"]
)
def test_stored_paths_that_leave_the_scan_are_refused(written: Written, column: str, stored: str) -> None:
    edit_rows(set_row(4, **{column: stored}))(written.root)
    with pytest.raises(BadInputError) as err:
        Scan.open(written.root)
    assert str(err.value) == (
        f"{written.root / FRAMES_PARQUET}: row 4 (frame {written.frame_ids[4]}): {column} path {stored!r}"
        " leaves the scan folder (stored paths are relative, without '..')"
    )


def test_symlinks_inside_the_scan_may_point_anywhere(written: Written, tmp_path: Path) -> None:
    """As `import --link` makes them: the stored path is relative and inside, the link is absolute."""
    outside = tmp_path / "dataset"
    outside.mkdir()
    for row in range(N):
        link = _file(written, "rgb", row)
        link.rename(outside / link.name)
        link.symlink_to((outside / link.name).resolve())
    (written.root / "depth").rename(outside / "depth")
    (written.root / "depth").symlink_to(outside / "depth", target_is_directory=True)
    frames = list(Scan.open(written.root).iter_frames())
    assert len(frames) == N
    np.testing.assert_array_equal(frames[3].rgb, written.rgbs[3])
