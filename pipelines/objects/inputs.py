"""What an object backend consumes, frame by frame: depth, pose and covariance, and the frame's thing
detections with their masks decoded ahead in the frame loop's prefetch pool (the scan reader decodes
depth ahead in its own), in scan order, memory bounded by the prefetch window. The detections are the
scan's own or an upstream stage's (refine-detections); mask paths are relative to their table's folder.

Stuff rows (wall, floor, ceiling) are not objects and are left out. Masks are decoded only for the rows
a backend will map (score ≥ `score_min`); the others keep only their box (enough to tell that an
object was seen, see boxes/nondetection.py).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.io.detections import NO_MASK, THING, Detections, read_scan_detections
from pipelines.io.frames import FrameLoop
from pipelines.io.inputs import DetectionsSource
from pipelines.io.masks import read_mask
from pipelines.io.scan_reader import Frame, Scan


@dataclass
class FrameView:
    """What observing needs of a frame: depth, pose, pose covariance, camera."""

    depth: np.ndarray  # (H, W) float32 m, 0/NaN invalid
    T_world_cam: np.ndarray
    pose_cov: np.ndarray  # 6×6 (the frame's, or the configured default)
    camera: PinholeCamera


@dataclass
class FrameDetections:
    """A frame's thing detections: ids, boxes (D, 4), probabilities (D, K+1), scores, decoded masks
    (None where not decoded or the detection has none)."""

    det: np.ndarray
    box: np.ndarray
    probs: np.ndarray
    score: np.ndarray
    masks: list[np.ndarray | None]
    decode_s: float = 0.0  # time spent decoding the masks (in a worker thread)


def load_detections(scan: Scan, source: DetectionsSource) -> Detections:
    """The thing detections of `source` (the scan's own or refined ones), checked against the scan's
    frames; BadInputError names the file otherwise."""
    missing = "the object map needs detections (run `semmap detect` first)"
    dets = read_scan_detections(source.table, len(scan.meta.labels), scan.frame_ids, missing)
    return dets.select(dets.kind == THING)


def iter_inputs(
    scan: Scan,
    source: DetectionsSource,
    dets: Detections,
    score_min: float,
    default_cov: np.ndarray,
    loop: FrameLoop,
) -> Iterator[tuple[Frame, FrameView, FrameDetections]]:
    """Yield each usable frame of `loop` with its view and detections, in scan order; masks are read
    from the detections' folder (`source.root`), decoded ahead in the loop's prefetch pool."""
    by_frame = dets.by_frame()
    empty = np.zeros(0, np.int64)
    W, H = scan.camera.width, scan.camera.height

    def load(i: int) -> FrameDetections:
        t = time.perf_counter()
        rows = by_frame.get(int(scan.frame_ids[i]), empty)
        wanted = (dets.score[rows] >= score_min) & (dets.mask[rows] != NO_MASK)
        masks = [
            read_mask(source.mask_path(dets.mask[r]), W, H) if w else None
            for r, w in zip(rows, wanted, strict=True)
        ]
        return FrameDetections(
            dets.det[rows], dets.box[rows].astype(np.float64), dets.probs[rows].astype(np.float64),
            dets.score[rows].astype(np.float64), masks, time.perf_counter() - t,
        )  # fmt: skip

    for frame, fd in loop.frames_with(load, rgb=False):
        cov = frame.pose_cov if frame.pose_cov is not None else default_cov
        yield frame, FrameView(frame.depth, frame.T_world_cam, cov, scan.camera), fd
