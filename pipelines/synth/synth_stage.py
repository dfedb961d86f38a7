"""`semmap synth`: a synthetic scan (or two sessions of one) with exact ground truth, streamed to disk.

One session: OUT is the scan. Two sessions (`sessions = 2`): OUT/session1 and OUT/session2, the
second rendered after pipelines.synth.sessions.change_objects moved, removed or added a share of
the objects, driven on a new trajectory, with the list of changes in session2/gt/changes.json.
Frames are rendered, given sensor noise and handed to the ScanWriter (and to the simulated
detector) one at a time: memory stays flat in the number of frames. Output is all or nothing.
The layout is planned and rendered in its own frame; poses, covariances and gt/ are written in the
world frame (world_frame.py: keys world_yaw_deg and world_offset_m).
"""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.io.atomic import atomic_directory
from pipelines.io.inputs import SCAN, Input
from pipelines.io.scan_format import ScanMeta
from pipelines.io.scan_writer import ScanWriter
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.gt import CHANGES_JSON
from pipelines.synth.coco_labels import COCO_LABELS
from pipelines.synth.coverage import plan_coverage
from pipelines.synth.detector import SimulatedDetector
from pipelines.synth.ground_truth import Visibility, write_ground_truth
from pipelines.synth.home_large import generate_home
from pipelines.synth.layout import Layout
from pipelines.synth.old_places import OldPlaceVisibility
from pipelines.synth.pose_noise import noisy_poses
from pipelines.synth.procedural import generate_layout
from pipelines.synth.render import Renderer
from pipelines.synth.scene import build_scene
from pipelines.synth.sensor import sensor_depth
from pipelines.synth.sessions import change_objects
from pipelines.synth.world_frame import WorldFrame

STAGE = "synth"
INPUTS: tuple[Input, ...] = ()  # generated from the configuration alone
OUTPUTS = (SCAN,)  # a scan folder (two sessions: one per session under OUT) with its gt/
KINECT = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5, 1000.0)


def camera_for(config: dict) -> PinholeCamera:
    """The Kinect-like camera at the configured resolution."""
    w, h = int(config["width"]), int(config["height"])
    return KINECT if (w, h) == (KINECT.width, KINECT.height) else KINECT.scaled(w, h)


def load_layout(config: dict) -> Layout:
    seed = int(config["seed"])
    if config["layout"]:
        return Layout.load(Path(config["layout"]), COCO_LABELS)
    return (generate_home if config["building"] == "home-large" else generate_layout)(config, seed)


@dataclass(frozen=True)
class Inputs:
    """synth reads no artifact. The layout file it may render stays the configuration key `layout`: it is
    recorded with the configuration in scan.json's `source`, and config files and `--set` set it."""


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Generate the scan(s) at `out_dir` (`force`: replace it if it exists); its counts are the summary
    (layout sizes and, per session, counts, timings, path), its timings_s the total. `strict` changes
    nothing: synth has no input frames that could be broken."""
    t0 = time.perf_counter()
    progress = progress or SilentProgress()
    seed = int(config["seed"])
    layout = load_layout(config)
    world = WorldFrame.from_config(config)  # what is written is in the world frame, images are not moved
    sessions = [(1, layout, None)]
    if config["sessions"] == 2:
        changed, changes = change_objects(layout, float(config["change"]), seed + 1)
        sessions.append((2, changed, changes))
    out = Path(out_dir)
    context = atomic_directory(out, overwrite=force) if len(sessions) > 1 else nullcontext(out)
    summary: dict = {
        "layout": layout.name,
        "rooms": len(layout.rooms),
        "walls": len(layout.walls),
        "openings": len(layout.openings),
        "objects": len(layout.objects),
        "sessions": [],
    }
    with context as root:
        for session, lay, changes in sessions:
            dst = root / f"session{session}" if len(sessions) > 1 else root
            summary["sessions"].append(
                _session(
                    dst,
                    lay,
                    config,
                    seed + 1000 * (session - 1),
                    session,
                    changes,
                    world,
                    progress,
                    overwrite=force and len(sessions) == 1,
                )
            )
    return StageResult(STAGE, out, summary, {"total": round(time.perf_counter() - t0, 3)})


def _session(
    dst: Path,
    layout: Layout,
    config: dict,
    seed: int,
    session: int,
    changes: list[dict] | None,
    world: WorldFrame,
    progress: Progress,
    *,
    overwrite: bool,
) -> dict:
    t0 = time.perf_counter()
    camera = camera_for(config)
    look = seed if int(config["appearance_seed"]) < 0 else int(config["appearance_seed"])
    mesh = build_scene(layout, look, bool(config["distinct_faces"]))
    renderer = Renderer(mesh, camera, look, int(config["texture_size"]))
    traj, unseen = plan_coverage(layout, renderer, config, seed)
    poses, covs = noisy_poses(traj, config, seed + 1)
    poses, covs = world.poses(poses), world.covariances(covs)
    rng = np.random.default_rng(seed + 2)
    detector = None
    if config["detector"] != "none":
        objects = {o.instance: (o.label, o.in_label_set) for o in layout.objects}
        detector = SimulatedDetector(list(COCO_LABELS), objects, config["detector"], seed + 3)
    meta = ScanMeta(
        name=dst.name if session > 1 else Path(dst).name,
        camera=camera,
        source={"format": "semmap-synth", "session": session, "layout": layout.name, "config": config},
        labels=list(COCO_LABELS),
    )
    visibility = Visibility(mesh)
    old_places = OldPlaceVisibility(changes or [], camera)
    t_setup = time.perf_counter() - t0
    progress.start(len(traj), f"rendering {dst.name}")
    with ScanWriter(dst, meta, overwrite=overwrite) as writer:
        for i in range(len(traj)):
            frame = renderer.render(traj.T_world_cam[i])
            depth = sensor_depth(frame.depth, frame.cos_incidence, config, rng)
            writer.add_frame(
                i,
                float(traj.timestamps[i]),
                poses[i],
                rgb=frame.rgb,
                depth_m=depth,
                pose_cov=None if covs is None else covs[i],
            )
            visibility.add(frame.element, renderer.openings_seen(traj.T_world_cam[i], frame.depth))
            old_places.add(traj.T_world_cam[i], frame.depth)
            if detector is not None:
                detector.detect(i, frame.instance, frame.stuff, depth)
            progress.advance()
        detections = detector.write(writer) if detector is not None else {}
        write_ground_truth(
            writer.root,
            layout,
            mesh,
            traj.timestamps,
            traj.T_world_cam,
            visibility,
            session,
            config["gt_points_per_m2"],
            seed,
            world,
        )
        if changes is not None:
            old_places.annotate(changes)
            CHANGES_JSON.write(world.changes(changes), writer.root)
    progress.finish()
    elapsed = time.perf_counter() - t0
    return {
        "path": str(dst),
        "session": session,
        "frames": len(traj),
        "duration_s": float(traj.timestamps[-1]),
        "poses": config["poses"],
        "detector": config["detector"],
        "detections": detections,
        "setup_s": t_setup,
        "time_s": elapsed,
        "fps": len(traj) / max(elapsed - t_setup, 1e-9),
        "unseen": unseen,
    }
