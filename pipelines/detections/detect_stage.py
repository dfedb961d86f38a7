"""The `detect` stage: an ONNX box detector over a scan's frames, with masks from depth, written into the
scan itself (`detections.parquet`, `masks/`, and the detector's record in `scan.json`), or into a new scan
folder OUT that holds those three and links every other entry of the scan.

Frames are decoded ahead in the reader's threads, run through the detector `batch` at a time, and their
masks are encoded to PNG in a small thread pool, so only the rows of the table are held (memory flat in
the scan's length). Everything is written into a hidden folder inside the scan and swapped in at the
end (or into a hidden folder that becomes OUT): an error or Ctrl-C leaves the scan exactly as it was.
The run's manifest goes to the output's `detect/` (in a pipeline, OUT/detect/): an unchanged rerun is
skipped.

Stuff rows of an earlier detections.parquet (the wall, floor and ceiling masks of a panoptic source) are
kept, renumbered after the frame's new things, with their masks: the floor plan's wall masks survive a
re-detection. Earlier thing rows are replaced.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import time
import uuid
from collections import defaultdict
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pipelines import __version__
from pipelines.detections.depth_masks import object_mask, pixel_range
from pipelines.detections.runners import open_detector
from pipelines.detections.runners.common import Detector, Kept, class_probs
from pipelines.detections.runners.labels import label_map
from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput, is_up_to_date
from pipelines.io.atomic import atomic_directory
from pipelines.io.detections import NO_MASK, STUFF, THING, Detections, read_detections, write_detections
from pipelines.io.frames import FrameLoop, tick
from pipelines.io.inputs import SCAN, SCAN_DETECTIONS, Input
from pipelines.io.masks import link_or_copy, mask_name, write_mask
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET, SCAN_JSON
from pipelines.io.scan_reader import Frame, Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.scan import MASKS_DIR

STAGE = "detect"
INPUTS = (Input(SCAN),)
OUTPUTS = (SCAN_DETECTIONS,)  # into the working scan (detections.parquet + masks/)
_MASK_WRITERS = 2
_MAX_PENDING_WRITES = 64
# Main-thread steps of the frame loop, then the mask PNG encoding (pool threads, overlapping the loop).
_STEPS = ("decode_wait", "preprocess", "inference", "decode_nms", "masks", "write", "mask_png")


class FrameDetector:
    """The frame loop's state: the detector, the label mapping, the rows so far and the step timings."""

    def __init__(self, scan: Scan, detector: Detector, scan_labels: list[str], config: dict, staging: Path):
        self.detector = detector
        self.labels_map = label_map(detector.labels, scan_labels)
        self.names = np.asarray([*scan_labels, "other"], dtype=object)  # label of each probs entry
        self.config = config
        self.use_depth = config["mask"] == "depth" and scan.has_depth
        self.fx = scan.camera.fx
        self.staging = staging  # mask paths are relative to it, as to the scan
        self.parts: list[Detections] = []
        self.things: dict[int, int] = {}  # frame → number of thing rows
        self.depth_masks = 0
        self.timings: dict[str, float] = defaultdict(float)
        self.warnings: list[str] = []  # about frames without colour image, then skipped frames
        self._pool = ThreadPoolExecutor(_MASK_WRITERS, thread_name_prefix="semmap-mask")
        self._pending: list[Future] = []

    def tick(self, step: str, t0: float) -> float:
        return tick(self.timings, step, t0)

    def process(self, frames: list[Frame]) -> None:
        """Detect in a batch of decoded frames and queue their masks for writing."""
        t = time.perf_counter()
        x, boxes = self.detector.prepare([f.rgb for f in frames])
        t = self.tick("preprocess", t)
        outputs = self.detector.infer(x)
        t = self.tick("inference", t)
        kept = self.detector.postprocess(outputs, boxes)
        t = self.tick("decode_nms", t)
        for frame, k in zip(frames, kept, strict=True):
            self.parts.append(self._rows(frame, k))
        self.tick("masks", t)

    def _rows(self, frame: Frame, kept: Kept) -> Detections:
        """The frame's thing rows; each box gets a mask (from depth, else the box) written in the pool."""
        ranges = [pixel_range(b) for b in kept.boxes]
        ok = np.array([u1 > u0 and v1 > v0 for u0, v0, u1, v1 in ranges], bool).reshape(-1)
        ranges = [r for r, keep in zip(ranges, ok, strict=True) if keep]  # no whole pixel: no mask
        probs = class_probs(kept.class_scores[ok], self.labels_map)
        top = probs.argmax(axis=1).astype(np.int32)
        n = len(ranges)
        paths = [mask_name(frame.frame, det) for det in range(n)]
        for rel, (u0, v0, u1, v1) in zip(paths, ranges, strict=True):
            full = np.zeros(frame.rgb.shape[:2], np.uint8)
            if self.use_depth and frame.depth is not None:
                crop, from_depth = object_mask(frame.depth[v0:v1, u0:u1], self.fx, self.config)
                self.depth_masks += from_depth
                full[v0:v1, u0:u1][crop] = 255
            else:
                full[v0:v1, u0:u1] = 255
            self._write(self.staging / rel, full)
        self.things[frame.frame] = n
        return Detections(
            frame=np.full(n, frame.frame, np.int32),
            det=np.arange(n, dtype=np.int32),
            label=self.names[top],
            label_index=top,
            score=kept.scores[ok],
            probs=probs,
            box=kept.boxes[ok],
            mask=np.asarray(paths, dtype=object).reshape(n),
            kind=np.full(n, THING, dtype=object),
        )

    def _write(self, path: Path, mask: np.ndarray) -> None:
        self._pending.append(self._pool.submit(_timed_write, path, mask))
        if len(self._pending) > _MAX_PENDING_WRITES:
            self._drain(_MAX_PENDING_WRITES // 2)

    def _drain(self, keep: int = 0) -> None:
        while len(self._pending) > keep:
            self.timings["mask_png"] += self._pending.pop(0).result()

    def close(self, wait: bool) -> None:
        """Finish (wait) or abandon the queued mask writes and stop the pool."""
        if wait:
            self._drain()
        for fut in self._pending:
            fut.cancel()
        self._pool.shutdown(wait=True)


def _timed_write(path: Path, mask: np.ndarray) -> float:
    """Write one mask PNG (in a pool thread); the seconds it took, for the step breakdown."""
    t = time.perf_counter()
    write_mask(path, mask)
    return time.perf_counter() - t


def kept_stuff(scan: Scan, n_entries: int) -> Detections:
    """The stuff rows of the scan's current detections.parquet (none without one), their probs re-made
    for the new label set (all mass on `other`)."""
    if not scan.detections_path.is_file():
        return Detections.empty(n_entries)
    old = read_detections(scan.detections_path, n_labels=len(scan.meta.labels))
    stuff = old.select(np.flatnonzero(old.kind == STUFF))
    probs = np.zeros((len(stuff), n_entries), np.float32)
    probs[:, -1] = 1.0
    return replace(stuff, probs=probs, track=None, source_det=None)


def place_stuff(stuff: Detections, things: dict[int, int], scan_root: Path, staging: Path) -> Detections:
    """Stuff rows renumbered after their frame's things (docs/detections-format.md), masks linked over."""
    if not len(stuff):
        return stuff
    order = np.lexsort((stuff.det, stuff.frame))
    stuff = stuff.select(order)
    det = np.empty(len(stuff), np.int32)
    masks = stuff.mask.copy()
    for frame, rows in stuff.by_frame().items():
        det[rows] = things.get(frame, 0) + np.arange(len(rows))
        for r in rows:
            if stuff.mask[r] != NO_MASK:
                src = scan_root / stuff.mask[r]
                if not src.is_file():
                    raise BadInputError(src, "missing mask of a stuff row of detections.parquet")
                masks[r] = mask_name(frame, int(det[r]))
                link_or_copy(src, staging / masks[r])
    stuff.det, stuff.mask = det, masks
    return stuff


@contextmanager
def staging_folder(root: Path) -> Iterator[Path]:
    """A hidden folder inside the scan for the new files; removed on any error or Ctrl-C."""
    tmp = root / f".{STAGE}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    (tmp / MASKS_DIR).mkdir(parents=True)
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def swap_in(staging: Path, root: Path) -> None:
    """Move the new masks/, detections.parquet and scan.json over the scan's, with Ctrl-C held off for
    the four renames so the three are never left out of step."""
    old = root / f".{MASKS_DIR}.old-{uuid.uuid4().hex[:8]}"
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        if (root / MASKS_DIR).exists() or (root / MASKS_DIR).is_symlink():
            (root / MASKS_DIR).rename(old)
        (staging / MASKS_DIR).rename(root / MASKS_DIR)
        os.replace(staging / DETECTIONS_PARQUET, root / DETECTIONS_PARQUET)
        os.replace(staging / SCAN_JSON, root / SCAN_JSON)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    if old.is_symlink():
        old.unlink()
    else:
        shutil.rmtree(old, ignore_errors=True)


@contextmanager
def output_folder(root: Path, out: Path, force: bool) -> Iterator[Path]:
    """The folder the new files go to: staged inside the scan and swapped in (`out` is the scan), or
    staged as the new scan folder `out`, which also gets a symlink to every other entry of the scan (but
    the scan's own detect/ record) and replaces an existing `out` only with `force`."""
    if out.exists() and out.resolve() == root.resolve():
        with staging_folder(root) as tmp:
            yield tmp
            swap_in(tmp, root)
        return
    with atomic_directory(out, overwrite=force) as tmp:
        (tmp / MASKS_DIR).mkdir()
        yield tmp
        for entry in root.iterdir():
            replaced = entry.name in (MASKS_DIR, DETECTIONS_PARQUET, SCAN_JSON, STAGE)  # STAGE: its record
            if not replaced and not entry.name.startswith("."):
                os.symlink(entry.resolve(), tmp / entry.name)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _frame_loop(scan: Scan, fd: FrameDetector, progress: Progress, strict: bool) -> tuple[int, FrameLoop]:
    """Run the detector over the scan's frames, `batch` at a time, and wait for the last mask PNG:
    (frames detected, the loop, whose clock includes that wait)."""
    frames, batch, size = 0, [], fd.config["batch"]
    loop = FrameLoop(scan, progress, "detect", fd.config["max_skipped_share"], strict=strict)
    try:
        with loop:
            for frame in loop.frames(rgb=True, depth=fd.use_depth):
                if frame.rgb is None:
                    fd.warnings.append(f"frame {frame.frame} has no colour image: not detected")
                    progress.warn(fd.warnings[-1])
                else:
                    batch.append(frame)
                if len(batch) == size:
                    fd.process(batch)
                    frames, batch = frames + len(batch), []
            if batch:
                fd.process(batch)
                frames += len(batch)
            t = time.perf_counter()
            fd.close(wait=True)
            fd.tick("write", t)
    except BaseException:
        fd.close(wait=False)
        raise
    fd.timings["decode_wait"] = loop.decode_wait_s
    return frames, loop


@dataclass(frozen=True)
class Inputs:
    """The scan to detect in, the detector's ONNX `model`, its architecture `arch` and its class-name file
    `labels` (None: COCO's 80)."""

    scan: Scan
    model: Path
    arch: str
    labels: Path | None = None


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict[str, Any],
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
    manifest_root: Path | None = None,
) -> StageResult:
    """Detect objects in every frame of the scan, replacing its thing detections (`out_dir` is the scan),
    or writing them into the new scan folder `out_dir` (replaced if it exists only with `force`).

    The run is recorded in manifest_root/detect/ (default: out_dir/detect/, a stage folder, so the scan's
    input fingerprint ignores it; a pipeline passes its OUT) and skipped when up to date: its input
    fingerprint covers the scan's frames, images and depth, the model and the labels file but not the
    detections it replaces; its configuration fingerprint the model, arch and labels paths and `config`.
    It is redone when out_dir has no detections.parquet (a rerun of refine-poses rewrote the working
    scan), and with `force`. The result's out_dir is out_dir, in a pipeline the record's folder."""
    out = Path(out_dir)
    record_root = out if manifest_root is None else Path(manifest_root)
    root, model, labels = inputs.scan.root, Path(inputs.model), inputs.labels
    files = [
        p for p in (root / FRAMES_PARQUET, root / "rgb", root / "depth", model, labels) if p and p.exists()
    ]
    record = {
        "model": str(model.absolute()),
        "arch": inputs.arch,
        "labels": "" if labels is None else str(Path(labels).absolute()),
        **config,
    }
    redo = force or not (out / DETECTIONS_PARQUET).is_file()
    # A new scan folder holding its own record: made (atomically, as a whole) before the record goes in.
    new_folder = record_root == out and not (out.exists() and out.resolve() == root.resolve())
    result = None
    if new_folder and (redo or not is_up_to_date(record_root, STAGE, record, inputs=files)):
        result = _detect(inputs, out, config, progress, strict, force)
        redo = True
    with StageOutput(record_root, STAGE, record, inputs=files, force=redo) as st:
        if not st.up_to_date:
            if result is None:
                result = _detect(inputs, out, config, progress, strict, force)
            st.counts.update(result.counts)
            st.timings_s.update(result.timings_s)
            st.warnings.extend(result.warnings)
    return st.result if manifest_root is not None else replace(st.result, out_dir=out)


def _detect(
    inputs: Inputs,
    out: Path,
    config: dict[str, Any],
    progress: Progress | None,
    strict: bool,
    force: bool,
) -> StageResult:
    """One detection run (`run` without its manifest)."""
    t_start = time.perf_counter()
    progress = progress or SilentProgress()
    scan, model, arch, labels = inputs.scan, Path(inputs.model), inputs.arch, inputs.labels
    if not scan.has_rgb:
        raise BadInputError(scan.root / FRAMES_PARQUET, "detection needs colour images (column rgb is empty)")
    detector = open_detector(model, arch, config, labels)
    scan_labels = list(scan.meta.labels) or list(detector.labels)
    n_entries = len(scan_labels) + 1
    stuff = kept_stuff(scan, n_entries)
    with output_folder(scan.root, out, force) as tmp:
        fd = FrameDetector(scan, detector, scan_labels, config, tmp)
        frames, loop = _frame_loop(scan, fd, progress, strict)
        loop.require(frames)
        t = time.perf_counter()
        things = Detections.concat(fd.parts, n_entries)
        table = Detections.concat([things, place_stuff(stuff, fd.things, scan.root, tmp)], n_entries)
        write_detections(tmp / DETECTIONS_PARQUET, table.select(np.lexsort((table.det, table.frame))))
        record = {
            "model": str(model.absolute()),
            "model_name": model.stem,
            "model_sha256": _sha256(model),
            "arch": arch,
            "labels_file": None if labels is None else str(Path(labels).absolute()),
            "input_size": list(detector.arch.input_hw[::-1]),
            "score_min": config["score_min"],
            "nms_iou": config["nms_iou"],
            "mask": "depth" if fd.use_depth else "box",
            "device": config["device"],
            "frames": frames,
            "skipped_frames": loop.skipped,
            "things": len(things),
            "stuff_kept": len(stuff),
            "time_per_frame_s": round(loop.loop_s / frames, 5),
            "ms_per_frame": {k: round(1000.0 * fd.timings[k] / frames, 3) for k in _STEPS},
            "semmap_version": __version__,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        replace(scan.meta, labels=scan_labels, detections=record).save(tmp / SCAN_JSON)
        fd.tick("write", t)
    counts = {
        "frames": frames,
        "skipped_frames": loop.skipped,
        "things": len(things),
        "stuff_kept": len(stuff),
        "depth_masks": fd.depth_masks,
        "box_masks": len(things) - fd.depth_masks,
        "labels": len(scan_labels),
        "labels_from": "scan" if scan.meta.labels else "model",
        "fps": loop.fps(frames),
        "time_per_frame_s": record["time_per_frame_s"],
    }
    timings = {k: round(fd.timings[k], 4) for k in _STEPS}
    loop.record(timings, fd.warnings, decode_wait=False)  # decode_wait is one of _STEPS
    timings["total"] = round(time.perf_counter() - t_start, 4)
    return StageResult(STAGE, out, counts, timings, False, fd.warnings)
