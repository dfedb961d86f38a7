"""The `objects` stage: an object instance map from detections (the scan's own, or refined ones of
an upstream refine-detections), frames streamed, only the map kept; with a previous map (an earlier
run's OUT/objects) the earlier map is loaded and updated (a second session: moved and removed objects
are forgotten, new ones added); with a floor plan folder its walls are drawn under the top view."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.core.pose_uncertainty import isotropic_pose_covariance
from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput
from pipelines.io.frames import FrameLoop
from pipelines.io.inputs import DETECTIONS, DETECTIONS_INPUT, SCAN, DetectionsSource, Input
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables import floorplan
from pipelines.io.tables.objects import OBJECTS
from pipelines.io.tables.objects import STAGE_DIR as OBJECTS_DIR
from pipelines.objects.artifacts import write_artifacts
from pipelines.objects.backends import get_backend
from pipelines.objects.boxes.boxes_config import BACKEND_BOXES
from pipelines.objects.inputs import iter_inputs, load_detections
from pipelines.objects.model import MapObject, read_objects

STAGE = OBJECTS_DIR
# thing detections (refined or the scan's own), the floor plan's walls (when OUT/floorplan has them)
INPUTS = (Input(SCAN), DETECTIONS_INPUT, Input(floorplan.STAGE_DIR, optional=True))
OUTPUTS = (STAGE,)


@dataclass(frozen=True)
class Inputs:
    """What the object map reads: the scan (depth, poses), its thing detections (OUT/detections of
    refine-detections; None: the scan's own), the floor plan folder whose walls the top view draws (None:
    none), and the previous map to update (an earlier run's OUT/objects or that OUT; None: a new map)."""

    scan: Scan
    detections: DetectionsSource | None = None
    floorplan: Path | None = None
    previous: Path | None = None


def floorplan_in(out: Path) -> Path | None:
    """OUT/floorplan when it holds a floor plan's walls (what `semmap objects` and the runner pass)."""
    folder = Path(out) / floorplan.STAGE_DIR
    return folder if floorplan.WALLS.path(folder).is_file() else None


def previous_map(map_dir: Path, n_entries: int) -> tuple[Path, list[MapObject]]:
    """objects.parquet of an earlier run (OUT or OUT/objects) and its objects."""
    root = Path(map_dir)
    path = OBJECTS.path(root) if OBJECTS.path(root).is_file() else OBJECTS.path(root / STAGE)
    return path, read_objects(path, n_entries)


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Build (or update the previous) object map of the scan into OUT/objects/ (skipped when up to date
    unless `force`)."""
    progress = progress or SilentProgress()
    scan = inputs.scan
    backend = get_backend(config.get("backend", BACKEND_BOXES))
    if not scan.has_depth:
        raise BadInputError(
            scan.root / FRAMES_PARQUET, "the object map needs depth images (column depth is empty)"
        )
    source = inputs.detections or DetectionsSource.of_scan(scan.root)
    dets = load_detections(scan, source)
    labels = list(scan.meta.labels)
    read = list(dict.fromkeys([scan.root, source.root]))
    artifacts: dict[str, Path | None] = {SCAN: scan.root, DETECTIONS: source.table}
    previous: list[MapObject] = []
    if inputs.previous is not None:
        map_path, previous = previous_map(inputs.previous, len(labels) + 1)
        read.append(map_path)
        artifacts["objects.previous"] = map_path.parent
    walls = None
    if inputs.floorplan is not None:
        walls = floorplan.WALLS.path(inputs.floorplan)
        if not walls.is_file():
            raise BadInputError(walls, "missing (the floor plan folder has no walls)")
        read.append(walls)
        artifacts[floorplan.STAGE_DIR] = inputs.floorplan
    session = max((o.session for o in previous), default=0) + 1
    with StageOutput(out_dir, STAGE, config, inputs=read, artifacts=artifacts, force=force) as st:
        if st.up_to_date:
            return st.result
        mapper = backend.make_mapper(
            config, session, previous, **({"scan": scan} if backend.needs_scan else {})
        )
        sigma_t, sigma_r = config["pose_sigma"]
        default_cov = isotropic_pose_covariance(sigma_t, np.radians(sigma_r))
        timings = {"masks_decode": 0.0}
        frames = no_depth = 0
        description = f"object map ({backend.name})"
        loop = FrameLoop(scan, progress, description, config["max_skipped_share"], strict=strict)
        with loop:
            for frame, view, fd in iter_inputs(scan, source, dets, config["score_min"], default_cov, loop):
                timings["masks_decode"] += fd.decode_s
                if view.depth is None:
                    no_depth += 1
                else:
                    mapper.step(frame.frame, view, fd)
                    frames += 1
        loop.require(frames, problem="no usable frame (every frame was broken or without depth)")
        objects = mapper.finish()
        t = time.perf_counter()
        written = {o.instance for o in objects}
        links = mapper.resolved_links(written)
        write_artifacts(st.dir, objects, labels, links, session, walls)
        if backend.write_extra is not None:
            backend.write_extra(mapper, st.dir, labels)
        timings["write"] = time.perf_counter() - t
        compute = sum(mapper.timings.values())
        active = [o for o in objects if o.active]
        st.counts.update({
            "backend": backend.name, "session": session, "frames": frames,
            "skipped_frames": loop.skipped, "frames_without_depth": no_depth,
            "detections": len(dets), "previous_objects": len(previous),
            "objects": len(active), "removed_objects": len(objects) - len(active),
            "fps": loop.fps(frames),
            "fps_compute": round(frames / max(compute, 1e-9), 2),
            **dict(sorted(mapper.counts.items())),
        })  # fmt: skip
        st.timings_s.update({k: round(v, 4) for k, v in {**timings, **mapper.timings}.items()})
        loop.record(st.timings_s, st.warnings)
        st.timings_s["compute"] = round(compute, 4)
        st.timings_s["per_frame"] = round(compute / frames, 6)
    return st.result
