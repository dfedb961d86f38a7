"""What every importer shares: the source description a format module returns, and the conversion
of that description into a `semmap-scan/1` folder (frame selection, SO(3) projection of poses,
z-up alignment, pose covariance, image checks, broken-frame handling, detections of the imported
frames, atomic writing).

A format module only parses its dataset into a `SourceScan`; `import_scan` does the rest.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipelines import __version__
from pipelines.core.camera import PinholeCamera
from pipelines.core.gravity import alignment_to_z_up, up_from_horizontal_planes, up_prior_from_cameras
from pipelines.core.se3 import make_T, project_to_so3, rotation_deviation, transform_points
from pipelines.errors import BadInputError, BrokenFrameError
from pipelines.io.detections import Detections, write_detections
from pipelines.io.images import read_depth, read_depth_raw, read_rgb
from pipelines.io.inputs import SCAN, Input
from pipelines.io.parallel import bounded_map, default_workers
from pipelines.io.scan_format import DETECTIONS_PARQUET, ScanMeta
from pipelines.io.scan_writer import ScanWriter
from pipelines.io.stage import Progress, SilentProgress

# A source rotation whose singular values deviate from 1 by more than this is bad input; below it
# the rotation is projected onto SO(3) (7-Scenes' deviate by about 1e-4).
SO3_TOLERANCE = 1e-2
# Frames whose depth is used to find the floor plane when a dataset has no gravity vector.
INPUTS: tuple[Input, ...] = ()  # the source is a dataset folder, not an artifact
OUTPUTS = (SCAN,)  # a scan folder: in a pipeline, the working scan of the stages after it
_GRAVITY_FRAMES = 12
_GRAVITY_PIXEL_STRIDE = 4

DepthTransform = Callable[[np.ndarray], np.ndarray]
RgbTransform = Callable[[np.ndarray], np.ndarray]


@dataclass
class SourceFrame:
    """One frame as the dataset gives it (pose in the dataset's own world, possibly not orthonormal).

    rgb: None for a frame without image (detection-only datasets).
    broken: why the format module already knows the frame is unusable (e.g. its pose file is
        missing); such a frame is skipped like any other broken frame, naming broken_path (the file
        at fault; pose_source when unset).
    """

    frame: int
    timestamp: float
    T_world_cam: np.ndarray
    rgb: Path | None
    depth: Path | None
    pose_source: str
    pose_cov: np.ndarray | None = None
    broken: str | None = None
    broken_path: str | None = None


@dataclass
class SourceScan:
    """A parsed dataset, ready to be converted.

    camera: the output scan's camera (intrinsics of the images as they will be written).
    up: the dataset's up direction (−gravity) in its world frame, when it ships one.
    depth_transform: uint16 source depth → float32 metres in the output camera (registration,
        invalid codes); None means the depth PNGs are used as they are with camera.depth_scale.
    rgb_transform: RGB array → RGB array in the output camera (e.g. resizing); None keeps the file.
    points_world: optional 3D points (e.g. a COLMAP model's) to find the floor when there is no depth.
    detections: per-frame detections the dataset ships (`frame` = SourceFrame.frame), written as the
        scan's detections.parquet; rows of frames that are not imported (stride, broken) are dropped.
    """

    name: str
    camera: PinholeCamera
    frames: list[SourceFrame]
    source: dict[str, Any]
    up: np.ndarray | None = None
    up_method: str = "gravity vector"
    depth_transform: DepthTransform | None = None
    rgb_transform: RgbTransform | None = None
    points_world: np.ndarray | None = None
    labels: list[str] = field(default_factory=list)
    detections: Detections | None = None


@dataclass(frozen=True)
class ImportOptions:
    """The options every importer takes (`semmap import --help`)."""

    stride: int = 1
    max_frames: int | None = None
    link: bool = False
    pose_sigma: tuple[float, float] | None = None  # (metres, degrees)


def pose_sigma_covariance(trans_m: float, rot_deg: float) -> np.ndarray:
    """Diagonal 6×6 covariance [δt, δφ] of the documented isotropic noise model (--pose-sigma)."""
    return np.diag([trans_m**2] * 3 + [np.radians(rot_deg) ** 2] * 3)


def import_scan(
    src: SourceScan,
    dst: Path,
    options: ImportOptions,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> dict[str, Any]:
    """Convert a parsed dataset into a scan folder at dst (`force`: replace it if it exists; `strict`:
    fail on the first broken frame instead of skipping it); returns counts for the summary."""
    progress = progress or SilentProgress()
    frames = src.frames[:: max(1, options.stride)]
    if options.max_frames is not None:
        frames = frames[: options.max_frames]
    if not frames:
        raise BadInputError(src.source.get("path"), "no frames to import")
    skipped: list[BrokenFrameError] = []

    def skip(exc: BrokenFrameError) -> None:
        if strict:
            raise exc
        skipped.append(exc)
        progress.warn(f"skipping frame {exc.frame}: {exc}")

    frames, max_correction = _rigid_poses(frames, skip)
    if not frames:
        raise BadInputError(
            src.source.get("path"), f"no valid frame to import: all {len(skipped)} are broken"
        )
    R_align, up_method = _z_up_alignment(src, frames)
    A = make_T(R_align, np.zeros(3))  # source world → z-up world
    B = np.kron(np.eye(2), R_align)  # the same rotation on [δt, δφ]
    default_cov = None if options.pose_sigma is None else pose_sigma_covariance(*options.pose_sigma)

    source_info = {
        **src.source,
        "importer": f"semmap {__version__}",
        "R_zup_from_source": R_align.reshape(9).tolist(),
        "up_method": up_method,
        "so3_max_correction": max_correction,
        "stride": options.stride,
        "pose_sigma": None if options.pose_sigma is None else list(options.pose_sigma),
    }
    meta = ScanMeta(name=src.name, camera=src.camera, source=source_info, labels=src.labels)
    written: list[int] = []
    n_detections = None
    progress.start(len(frames), f"importing {src.name}")
    workers = default_workers()
    with (
        ScanWriter(dst, meta, overwrite=force, link=options.link) as writer,
        ThreadPoolExecutor(workers) as pool,
    ):
        for f, fut in zip(
            frames, bounded_map(pool, lambda f: _load(src, f), frames, 2 * workers), strict=True
        ):
            result = fut.result()
            progress.advance()
            if isinstance(result, BrokenFrameError):
                skip(result)
                continue
            rgb, depth = result
            cov = default_cov if f.pose_cov is None else B @ f.pose_cov @ B.T
            keep_depth = f.depth is not None and src.depth_transform is None
            writer.add_frame(
                f.frame,
                f.timestamp,
                A @ f.T_world_cam,
                rgb=rgb if src.rgb_transform else None,
                rgb_src=None if src.rgb_transform else f.rgb,
                depth_m=None if keep_depth else depth,
                depth_src=f.depth if keep_depth else None,
                pose_cov=cov,
            )
            written.append(f.frame)
        if not written:
            raise BadInputError(src.source.get("path"), "no valid frame to import")
        if src.detections is not None:
            dets = src.detections.select(np.isin(src.detections.frame, written))
            write_detections(writer.path(DETECTIONS_PARQUET), dets)
            n_detections = len(dets)
        # Recorded in scan.json too (the writer saves the metadata on a clean exit).
        meta.source["skipped_frames"] = [f"{e.frame}: {e}" for e in skipped]
    progress.finish()
    return {
        "frames": len(written),
        "skipped": len(skipped),
        "detections": n_detections,
        "skipped_frames": meta.source["skipped_frames"],
        "so3_max_correction": max_correction,
        "up_method": up_method,
    }


def _rigid_poses(
    frames: list[SourceFrame], skip: Callable[[BrokenFrameError], None]
) -> tuple[list[SourceFrame], float]:
    """Project nearly rigid rotations onto SO(3); frames with NaN or far-from-rigid poses are broken."""
    kept, worst = [], 0.0
    for f in frames:
        if f.broken is not None:
            skip(BrokenFrameError(f.broken_path or f.pose_source, f.broken, f.frame))
            continue
        T = np.asarray(f.T_world_cam, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            skip(BrokenFrameError(f.pose_source, "pose has NaN or infinite values", f.frame))
            continue
        dev = rotation_deviation(T[:3, :3])
        if dev > SO3_TOLERANCE or np.linalg.det(T[:3, :3]) <= 0:
            skip(
                BrokenFrameError(
                    f.pose_source,
                    f"rotation is not orthonormal (singular values off by {dev:.2g}, "
                    f"tolerance {SO3_TOLERANCE:g})",
                    f.frame,
                )
            )
            continue
        worst = max(worst, dev)
        T = T.copy()
        T[:3, :3] = project_to_so3(T[:3, :3])
        T[3] = [0.0, 0.0, 0.0, 1.0]
        f.T_world_cam = T
        kept.append(f)
    return kept, worst


def _z_up_alignment(src: SourceScan, frames: list[SourceFrame]) -> tuple[np.ndarray, str]:
    """Rotation from the dataset's world to semmap's z-up world, and how it was found."""
    if src.up is not None:
        return alignment_to_z_up(src.up), src.up_method
    prior = up_prior_from_cameras(np.stack([f.T_world_cam[:3, :3] for f in frames]))
    points = src.points_world
    if points is None and frames[0].depth is not None:
        points = _sample_world_points(src, frames)
    up = None if points is None or len(points) == 0 else up_from_horizontal_planes(points, prior)
    if up is None:
        return alignment_to_z_up(prior), "camera up prior (no horizontal plane found)"
    return alignment_to_z_up(up), "dominant horizontal plane"


def _sample_world_points(src: SourceScan, frames: list[SourceFrame]) -> np.ndarray:
    picks = np.unique(np.linspace(0, len(frames) - 1, min(_GRAVITY_FRAMES, len(frames))).astype(int))
    clouds = []
    for i in picks:
        f = frames[i]
        try:
            depth = _depth_metres(src, f)
        except BadInputError:
            continue
        pts, _ = src.camera.depth_to_points(depth, stride=_GRAVITY_PIXEL_STRIDE)
        clouds.append(transform_points(f.T_world_cam, pts))
    return np.concatenate(clouds) if clouds else np.zeros((0, 3))


def _depth_metres(src: SourceScan, f: SourceFrame) -> np.ndarray:
    if src.depth_transform is None:
        return read_depth(f.depth, src.camera.depth_scale, (src.camera.width, src.camera.height))
    raw = read_depth_raw(f.depth)
    try:
        return src.depth_transform(raw)
    except BadInputError as exc:  # a transform sees only the array: name its file here
        raise BadInputError(f.depth, exc.problem) from None


def _load(src: SourceScan, f: SourceFrame) -> tuple[np.ndarray | None, np.ndarray | None] | BrokenFrameError:
    """Decode and check one frame's images (in a worker thread); errors are returned, not raised."""
    try:
        rgb = None
        if f.rgb is not None and src.rgb_transform is not None:
            rgb = src.rgb_transform(read_rgb(f.rgb))
        elif f.rgb is not None:
            read_rgb(f.rgb, (src.camera.width, src.camera.height))
        depth = None
        if f.depth is not None:
            depth = _depth_metres(src, f)
            if not np.any(depth > 0):
                return BrokenFrameError(f.depth, "depth image has no valid pixel", f.frame)
    except BadInputError as exc:
        return BrokenFrameError(exc.path, exc.problem, f.frame)
    return rgb, depth
