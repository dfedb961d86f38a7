"""The `detections` stage of `semmap refine-detections`: the scan's detections refined into OUT/detections/.

Frames are streamed in time order (depth decoded ahead in threads only when the scan has depth and the
configuration uses it); the state is the live tracks (refiner.py). With `direction = "both"` a second
pass streams them in reverse order and each frame is merged with the first pass's rows (smoothing.py).
The output table has the input's schema plus `track` and `source_det`; masks of detections are
hard-linked, re-proposals get their propagated mask as a 1-bit PNG.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.detections.propagation import MaskCrop, crop_mask
from pipelines.detections.refiner import FrameInput, OutputRow, Refiner
from pipelines.detections.smoothing import MergeCounts, TrackJoin, merge_frame
from pipelines.io.artifacts import StageOutput
from pipelines.io.detections import (
    NO_MASK,
    NO_TRACK,
    THING,
    Detections,
    read_scan_detections,
    write_detections,
)
from pipelines.io.frames import FrameLoop, tick
from pipelines.io.inputs import DETECTIONS, SCAN, SCAN_DETECTIONS, DetectionsSource, Input
from pipelines.io.masks import link_or_copy, mask_name, read_mask, write_mask
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.scan import DETECTIONS as DETECTIONS_TABLE
from pipelines.io.tables.scan import MASKS_DIR, REFINE_DIR

STAGE = REFINE_DIR
TABLE = DETECTIONS_TABLE.name
INPUTS = (Input(SCAN), Input(SCAN_DETECTIONS))
OUTPUTS = (DETECTIONS,)  # OUT/detections/: objects and floorplan read it when it is in their pipeline


@dataclass(frozen=True)
class Inputs:
    """The scan (frames, poses, depth) and the detections to refine: its own (DetectionsSource.of_scan)
    or another table whose mask paths are relative to its folder."""

    scan: Scan
    detections: DetectionsSource


def load_input(inputs: Inputs) -> Detections:
    """The detections, checked against the scan's frames; BadInputError names the file otherwise."""
    scan, missing = inputs.scan, "the scan has no detections to refine"
    return read_scan_detections(inputs.detections.table, len(scan.meta.labels), scan.frame_ids, missing)


class _Writer:
    """Collects the output rows frame by frame and places their masks into the output folder."""

    def __init__(self, scan: Scan, source: DetectionsSource, out: Path, n_entries: int):
        self.source, self.out, self.n_entries = source, out, n_entries
        self.labels = [*scan.meta.labels, "other"]
        self.size = (scan.camera.width, scan.camera.height)
        self.chunks: dict[int, Detections] = {}
        self.track_ids: np.ndarray | None = None  # output id of each row's track id (None: the same)
        (out / MASKS_DIR).mkdir()

    def _mask(self, frame: int, det: int, source: str | None, warped: MaskCrop | None) -> str:
        """The output mask path of a row: the input mask hard-linked, a re-proposal's written, or none."""
        if warped is None and (source is None or source == NO_MASK):
            return NO_MASK
        name = mask_name(frame, det)
        if warped is not None:
            write_mask(self.out / name, warped.full(*self.size))
        else:
            link_or_copy(self.source.mask_path(source), self.out / name)
        return name

    def add(self, frame: int, rows: list[OutputRow], things: Detections, stuff: Detections) -> None:
        """A frame's refined things (by descending score; `source` indexes `things`), then its stuff rows
        unchanged (track −1); `det` is renumbered in that order."""
        rows = sorted(rows, key=lambda r: -r.score)  # stable: equal scores keep their order
        n, n_stuff = len(rows), len(stuff)
        probs = np.array([r.probs for r in rows], np.float64).reshape(n, self.n_entries)
        index = probs.argmax(axis=1).astype(np.int32)
        masks = [
            self._mask(frame, k, None if r.source < 0 else things.mask[r.source], r.mask)
            for k, r in enumerate(rows)
        ]
        masks += [self._mask(frame, n + k, stuff.mask[k], None) for k in range(n_stuff)]
        source_det = [NO_TRACK if r.source < 0 else int(things.det[r.source]) for r in rows]
        self.chunks[frame] = Detections(
            frame=np.full(n + n_stuff, frame, np.int32),
            det=np.arange(n + n_stuff, dtype=np.int32),
            label=np.array([self.labels[i] for i in index] + list(stuff.label), object),
            label_index=np.concatenate([index, stuff.label_index]).astype(np.int32),
            score=np.concatenate([[r.score for r in rows], stuff.score]).astype(np.float32),
            probs=np.vstack([probs, stuff.probs]).astype(np.float32),
            box=np.vstack([np.array([r.box for r in rows]).reshape(n, 4), stuff.box]).astype(np.float32),
            mask=np.array(masks, object),
            kind=np.array([THING] * n + list(stuff.kind), object),
            track=np.array([r.track for r in rows] + [NO_TRACK] * n_stuff, np.int32),
            source_det=np.concatenate([source_det, stuff.det]).astype(np.int32),
        )

    def passthrough(self, frame: int, things: Detections, stuff: Detections) -> None:
        """A skipped frame's rows as they were (no track), so nothing the detector found is lost."""
        rows = [
            OutputRow(NO_TRACK, j, things.probs[j], float(things.score[j]), things.box[j])
            for j in range(len(things))
        ]
        self.add(frame, rows, things, stuff)

    def table(self, order: np.ndarray) -> Detections:
        """All rows, frames in the scan's order."""
        parts = [self.chunks[int(f)] for f in order if int(f) in self.chunks]
        if not parts:
            return Detections.empty(self.n_entries, refined=True)
        table = Detections.concat(parts, self.n_entries)
        if self.track_ids is not None:
            tracked = table.track != NO_TRACK
            table.track[tracked] = self.track_ids[table.track[tracked]]
        return table


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Refine the detections of the scan into out_dir/detections/ (skipped when up to date unless
    `force`)."""
    progress = progress or SilentProgress()
    scan, source = inputs.scan, inputs.detections
    dets = load_input(inputs)
    use_depth = config["depth"] == "auto" and scan.has_depth
    both = config["direction"] == "both"
    read = list(dict.fromkeys([scan.root, source.root]))  # the scan's own detections: the scan alone
    with StageOutput(out_dir, STAGE, config, inputs=read, force=force) as st:
        if st.up_to_date:
            return st.result
        writer = _Writer(scan, source, st.dir, dets.n_entries)
        total = len(scan) * (2 if both else 1)
        loop = FrameLoop(
            scan, progress, "refining detections", config["max_skipped_share"], strict=strict, total=total
        )
        passes = _Passes(scan, source, dets, use_depth, loop)
        with loop:
            refiner = Refiner(scan.camera, config)
            if both:
                counts, n_tracks = _forward_backward(passes, refiner, writer, config)
            else:
                passes.run(refiner, range(len(scan)), passes.timed("write", writer.add))
                counts, n_tracks = dict(refiner.counts), refiner.next_id
        timings, done = passes.timings, passes.done
        n_frames = len(done)
        loop.require(n_frames)
        for f, rows in passes.by_frame.items():
            if f not in done:
                writer.passthrough(f, *_split(dets.select(rows)))
        t = time.perf_counter()
        table = writer.table(scan.frame_ids)
        write_detections(st.dir / TABLE, table)
        tick(timings, "write", t)
        st.counts.update({
            "frames": n_frames, "skipped_frames": loop.skipped, "depth": use_depth,
            "input_things": int(np.sum(dets.kind == THING)),
            "output_things": int(np.sum(table.kind == THING)),
            "tracks": n_tracks, **dict(sorted(counts.items())),
            "fps": loop.fps(n_frames),
        })  # fmt: skip
        st.timings_s.update({k: round(v, 4) for k, v in timings.items()})
        loop.record(st.timings_s, st.warnings)
        st.timings_s["per_frame"] = round(timings["refine"] / n_frames, 6)
        st.timings_s["per_frame_with_masks_io"] = round(
            (timings["refine"] + timings["masks_read"] + timings["write"]) / n_frames, 6
        )
    return st.result


Consume = Callable[[int, list[OutputRow], Detections, Detections], None]


class _Passes:
    """Streams frames of the scan through a refiner in the stage's frame loop (depth decoded ahead),
    input masks read per frame; the frames refined (`done`) and the time of each step (`timings`)
    accumulate over the passes."""

    def __init__(
        self, scan: Scan, source: DetectionsSource, dets: Detections, use_depth: bool, loop: FrameLoop
    ):
        self.scan, self.source, self.dets, self.use_depth, self.loop = scan, source, dets, use_depth, loop
        self.by_frame = dets.by_frame()
        self.timings: dict[str, float] = defaultdict(float)
        self.done: set[int] = set()

    def run(self, refiner: Refiner, indices: Sequence[int], consume: Consume) -> None:
        """Refine the frames at `indices` in that order; `consume` gets each frame's rows, its thing and
        stuff detections (it accounts its own time in `timings`)."""
        W, H, empty = self.scan.camera.width, self.scan.camera.height, np.zeros(0, np.int64)
        for frame in self.loop.frames(rgb=False, depth=self.use_depth, indices=indices):
            t = time.perf_counter()
            things, stuff = _split(self.dets.select(self.by_frame.get(frame.frame, empty)))
            masks = [
                None if m == NO_MASK else crop_mask(read_mask(self.source.mask_path(m), W, H), b)
                for m, b in zip(things.mask, things.box, strict=True)
            ]
            t = tick(self.timings, "masks_read", t)
            out = refiner.step(
                FrameInput(frame.frame, frame.T_world_cam, frame.depth, things.box.astype(float),
                           things.probs.astype(float), things.score, masks)
            )  # fmt: skip
            tick(self.timings, "refine", t)
            consume(frame.frame, out, things, stuff)
            self.done.add(frame.frame)

    def timed(self, step: str, fn: Consume) -> Consume:
        """`fn` with its time added to `timings[step]`."""

        def consume(frame: int, rows: list[OutputRow], things: Detections, stuff: Detections) -> None:
            t = time.perf_counter()
            fn(frame, rows, things, stuff)
            tick(self.timings, step, t)

        return consume


def _forward_backward(passes: _Passes, forward: Refiner, writer: _Writer, config: dict) -> tuple[dict, int]:
    """The offline mode (smoothing.py): the causal refiner forward, its rows kept per frame (rows, not
    images), then backward over the frames it refined, each frame merged and written as it comes.
    The refiner counts of both passes summed, with the merge's; and the number of output tracks."""
    kept: dict[int, list[OutputRow]] = {}
    passes.run(forward, range(len(passes.scan)), lambda f, rows, *_: kept.__setitem__(f, rows))
    join, merge_counts = TrackJoin(forward.next_id), MergeCounts()
    backward = Refiner(passes.scan.camera, config)
    write = passes.timed("write", writer.add)

    def merge(frame: int, rows: list[OutputRow], things: Detections, stuff: Detections) -> None:
        t = time.perf_counter()
        merged = merge_frame(kept.pop(frame), rows, things.probs, config["likelihood_mix"],
                             config["duplicate_iou"], join, merge_counts)  # fmt: skip
        tick(passes.timings, "refine", t)
        write(frame, merged, things, stuff)

    ids = passes.scan.frame_ids
    order = [i for i in reversed(range(len(ids))) if int(ids[i]) in passes.done]
    passes.run(backward, order, merge)
    writer.track_ids = join.table(backward.next_id)
    counts = {k: forward.counts[k] + backward.counts[k] for k in forward.counts}
    m = merge_counts
    counts.update({
        "reproposed": m.forward + m.backward - m.paired - m.suppressed,
        "reproposed_forward": merge_counts.forward, "reproposed_backward": merge_counts.backward,
        "reproposals_paired": merge_counts.paired, "reproposals_suppressed": merge_counts.suppressed,
        "tracks_forward": forward.next_id, "tracks_backward": backward.next_id,
    })  # fmt: skip
    return counts, int(writer.track_ids.max(initial=-1)) + 1


def _split(dets: Detections) -> tuple[Detections, Detections]:
    """The thing rows and the stuff rows."""
    thing = dets.kind == THING
    return dets.select(thing), dets.select(~thing)
