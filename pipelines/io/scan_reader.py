"""Reading a scan folder: metadata checks up front, frames streamed lazily and decoded in a thread pool.

A broken scan (no scan.json, unknown version, unreadable frames.parquet, no frame) raises a
BadInputError at `Scan.open`. A broken frame (corrupt image, NaN or non-rigid pose, empty depth)
raises BrokenFrameError when loaded; `iter_frames` skips it with a warning unless `strict`, and
fails the whole pass (BadInputError naming frames.parquet) once more than `max_skipped_share` of the
frames it reads are broken: a scan whose images are mostly gone is bad input, not a short scan.
A frame whose `rgb` is null has no image (detection-only scans): it loads with `rgb` None.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import is_rigid
from pipelines.errors import BadInputError, BrokenFrameError
from pipelines.io.frame_config import DEFAULT_MAX_SKIPPED_SHARE
from pipelines.io.images import read_depth, read_rgb
from pipelines.io.parallel import bounded_map, default_workers, keep_frame_memory
from pipelines.io.parquet import read_table
from pipelines.io.scan_format import (
    DETECTIONS_PARQUET,
    FRAMES_COLUMN_TYPES,
    FRAMES_PARQUET,
    GT_DIR,
    POSE_RIGID_TOL,
    SCAN_JSON,
    ScanMeta,
    check_stored_paths,
    column_type_problem,
)

log = logging.getLogger(__name__)

SkipCallback = Callable[[BrokenFrameError], None]
_REQUIRED_COLUMNS = ("frame", "timestamp", "rgb", "depth", "T_world_cam")
_PATH_COLUMNS = ("rgb", "depth")


@dataclass
class Frame:
    """One decoded frame: RGB uint8 (H, W, 3), depth float32 metres (0 invalid), pose and covariance.

    rgb_path (and rgb) is None for a frame without image.
    """

    index: int
    frame: int
    timestamp: float
    T_world_cam: np.ndarray
    pose_cov: np.ndarray | None
    rgb_path: Path | None
    depth_path: Path | None
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None


@dataclass
class SkippedFrame:
    frame: int
    path: str
    problem: str


@dataclass
class Scan:
    """An opened scan folder; frames are decoded only when iterated."""

    root: Path
    meta: ScanMeta
    frame_ids: np.ndarray
    timestamps: np.ndarray
    rgb_paths: list[str | None]
    depth_paths: list[str | None]
    poses: np.ndarray
    pose_covs: list[np.ndarray | None]
    skipped: list[SkippedFrame] = field(default_factory=list)

    @classmethod
    def open(cls, root: str | Path) -> Scan:
        """Open and check a scan folder's scan.json and frames.parquet (not the images)."""
        root = Path(root)
        if not root.is_dir():
            raise BadInputError(root, "not a directory (expected a semmap scan folder)")
        meta = ScanMeta.load(root / SCAN_JSON)
        table = _read_frames_table(root / FRAMES_PARQUET)
        path = root / FRAMES_PARQUET
        frame_ids = np.asarray(table.column("frame").to_numpy(zero_copy_only=False), dtype=np.int64)
        timestamps = np.asarray(table.column("timestamp").to_numpy(zero_copy_only=False), dtype=float)
        if len(np.unique(frame_ids)) != len(frame_ids):
            raise BadInputError(path, "duplicate frame ids")
        if len(np.unique(timestamps)) != len(timestamps):
            ordered = np.sort(timestamps)
            dup = ordered[np.argmax(np.diff(ordered) == 0)]
            raise BadInputError(path, f"duplicate timestamps (e.g. {dup:.6f})")
        if np.any(np.diff(timestamps) < 0):
            raise BadInputError(path, "timestamps must increase with the row order")
        check_stored_paths(path, table, _PATH_COLUMNS)
        poses = _fixed_lists(table.column("T_world_cam"), 16, path, "T_world_cam").reshape(-1, 4, 4)
        covs: list[np.ndarray | None] = [None] * len(frame_ids)
        if "pose_cov" in table.column_names:
            for i, c in enumerate(table.column("pose_cov").to_pylist()):
                if c is not None:
                    if len(c) != 36:
                        raise BadInputError(path, f"pose_cov of row {i} must have 36 values")
                    covs[i] = np.asarray(c, dtype=float).reshape(6, 6)
        return cls(
            root=root,
            meta=meta,
            frame_ids=frame_ids,
            timestamps=timestamps,
            rgb_paths=table.column("rgb").to_pylist(),
            depth_paths=table.column("depth").to_pylist(),
            poses=poses,
            pose_covs=covs,
        )

    # -- summary properties ---------------------------------------------------------------------
    @property
    def camera(self) -> PinholeCamera:
        return self.meta.camera

    def __len__(self) -> int:
        return len(self.frame_ids)

    @property
    def has_depth(self) -> bool:
        return any(p is not None for p in self.depth_paths)

    @property
    def has_rgb(self) -> bool:
        """Whether any frame has a colour image (detection-only scans may have none or a few)."""
        return any(p is not None for p in self.rgb_paths)

    @property
    def has_pose_cov(self) -> bool:
        return any(c is not None for c in self.pose_covs)

    @property
    def detections_path(self) -> Path:
        return self.root / DETECTIONS_PARQUET

    @property
    def gt_files(self) -> list[str]:
        gt = self.root / GT_DIR
        return sorted(p.name for p in gt.iterdir()) if gt.is_dir() else []

    # -- frames -----------------------------------------------------------------------------------
    def frame_header(self, i: int) -> Frame:
        """Frame i's pose and paths, checked, without decoding images."""
        rgb_rel, depth_rel = self.rgb_paths[i], self.depth_paths[i]
        T = self.poses[i]
        fid = int(self.frame_ids[i])
        where = f"{self.root / FRAMES_PARQUET} (frame {fid})"
        if not np.all(np.isfinite(T)):
            raise BrokenFrameError(where, "pose has NaN or infinite values", fid)
        if not is_rigid(T, POSE_RIGID_TOL):
            raise BrokenFrameError(where, "pose is not a rigid transform (rotation not orthonormal)", fid)
        cov = self.pose_covs[i]
        if cov is not None and not _is_covariance(cov):
            raise BrokenFrameError(
                where, "pose_cov is not a finite symmetric positive semi-definite 6×6 matrix", fid
            )
        return Frame(
            index=i,
            frame=fid,
            timestamp=float(self.timestamps[i]),
            T_world_cam=T,
            pose_cov=cov,
            rgb_path=None if rgb_rel is None else self.root / rgb_rel,
            depth_path=None if depth_rel is None else self.root / depth_rel,
        )

    def load_frame(self, i: int, rgb: bool = True, depth: bool = True) -> Frame:
        """Decode frame i (a frame without image keeps rgb None); raises BrokenFrameError naming the file."""
        f = self.frame_header(i)
        size = (self.camera.width, self.camera.height)
        try:
            if rgb and f.rgb_path is not None:
                f.rgb = read_rgb(f.rgb_path, size)
            if depth and f.depth_path is not None:
                f.depth = read_depth(f.depth_path, self.camera.depth_scale, size)
        except BadInputError as exc:
            raise BrokenFrameError(exc.path, exc.problem, f.frame) from None
        if f.depth is not None and not np.any(f.depth > 0):
            raise BrokenFrameError(f.depth_path, "depth image has no valid pixel", f.frame)
        return f

    def iter_frames(
        self,
        *,
        rgb: bool = True,
        depth: bool = True,
        strict: bool = False,
        on_skip: SkipCallback | None = None,
        indices: Sequence[int] | None = None,
        workers: int | None = None,
        prefetch: int | None = None,
        max_skipped_share: float | None = DEFAULT_MAX_SKIPPED_SHARE,
    ) -> Iterator[Frame]:
        """Yield frames in order, decoding ahead in a thread pool; memory stays flat in scan length.

        Broken frames are skipped (recorded in `self.skipped`, reported to `on_skip`, logged)
        unless `strict`, where the first one raises. Frames whose image files are absent are found by
        one stat per file up front and never reach the decoders. When more than `max_skipped_share`
        of the frames to read are broken the pass raises BadInputError (skipped_share_problem) as
        soon as that is certain: before reading, when that many image files are absent, else once
        that many were skipped. None never raises (validate counts for itself).
        With `rgb=True`, a frame without image (null `rgb`) is still yielded, with `rgb` None: a
        stage that needs colour checks `has_rgb` first.
        """
        order = list(range(len(self))) if indices is None else list(indices)
        missing = self._missing_files(order, rgb, depth)
        share = None if strict else max_skipped_share  # strict: the first broken frame is the error
        if share is not None and too_many_skipped(len(missing), len(order), share):
            i = next(iter(missing))
            first_missing = BrokenFrameError(missing[i], "missing", int(self.frame_ids[i]))
            problem = skipped_share_problem(len(missing), len(order), share, first_missing, partial=False)
            raise BadInputError(self.root / FRAMES_PARQUET, problem)
        skipped, first = 0, None
        keep_frame_memory()
        workers = workers or default_workers()
        prefetch = prefetch or 2 * workers
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="semmap-decode") as pool:
            present = [i for i in order if i not in missing]
            decoded = bounded_map(pool, lambda i: self.load_frame(i, rgb, depth), present, prefetch)
            for read, i in enumerate(order, 1):
                try:
                    if i in missing:  # not worth a decoder's time (nor its pose's checks)
                        raise BrokenFrameError(missing[i], "missing", int(self.frame_ids[i]))
                    yield next(decoded).result()
                except BrokenFrameError as exc:
                    if strict:
                        raise
                    skipped, first = skipped + 1, first or exc
                    if share is not None and too_many_skipped(skipped, len(order), share):
                        problem = skipped_share_problem(skipped, len(order), share, first, read < len(order))
                        raise BadInputError(self.root / FRAMES_PARQUET, problem) from None
                    self.skipped.append(SkippedFrame(exc.frame, exc.path or "", exc.problem))
                    log.warning("skipping frame %d: %s", exc.frame, exc)
                    if on_skip is not None:
                        on_skip(exc)

    def _missing_files(self, order: list[int], rgb: bool, depth: bool) -> dict[int, Path]:
        """The rows of `order` with an image file to decode that is absent, each with the first such file
        (rgb before depth, as load_frame reads them), in reading order: one stat per file, no decoding."""
        columns = [paths for paths, wanted in ((self.rgb_paths, rgb), (self.depth_paths, depth)) if wanted]
        missing: dict[int, Path] = {}
        for i in order:
            files = (self.root / paths[i] for paths in columns if paths[i] is not None)
            absent = next((f for f in files if not f.is_file()), None)
            if absent is not None:
                missing[i] = absent
        return missing


def too_many_skipped(skipped: int, total: int, share: float) -> bool:
    """Whether `skipped` broken frames out of `total` read exceed the share a stage accepts."""
    return skipped > share * total


def skipped_share_problem(
    skipped: int, total: int, share: float, first: BrokenFrameError, partial: bool
) -> str:
    """The problem message of too_many_skipped; `partial`: reading stopped there, so `skipped` is a
    lower bound."""
    return (
        f"{'at least ' if partial else ''}{skipped} of {total} frames are missing or broken (more than"
        f" max_skipped_share {share:g}); first: frame {first.frame}: {first}"
    )


def _is_covariance(cov: np.ndarray) -> bool:
    if not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, atol=1e-12):
        return False
    return bool(np.linalg.eigvalsh(cov).min() >= -1e-12 * max(1.0, float(np.abs(cov).max())))


def _read_frames_table(path: Path) -> pa.Table:
    table = read_table(path, _REQUIRED_COLUMNS)
    problem = column_type_problem(table.schema, FRAMES_COLUMN_TYPES)
    if problem is not None:
        raise BadInputError(path, problem)
    if table.num_rows == 0:
        raise BadInputError(path, "empty scan (no frames)")
    for col in ("frame", "timestamp", "T_world_cam"):
        if table.column(col).null_count:
            raise BadInputError(path, f"column {col} has null values")
    return table


def _fixed_lists(column: pa.ChunkedArray, n: int, path: Path, name: str) -> np.ndarray:
    rows = column.to_pylist()
    if any(len(r) != n for r in rows):
        raise BadInputError(path, f"every {name} must have {n} values")
    return np.asarray(rows, dtype=float)
