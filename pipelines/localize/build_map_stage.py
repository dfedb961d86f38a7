"""The `localize_map` stage (`semmap localize build-map SCAN MAP`): keyframes with keypoints and their
descriptors, 3D map points lifted from depth (or, for a scan without depth, triangulated between
keyframes: triangulate.py), a plane per map point, VLAD vectors for retrieval.

Frames are streamed: per keyframe only its keypoints, descriptors and points are kept."""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput
from pipelines.io.frames import FrameLoop
from pipelines.io.inputs import SCAN, Input
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables import floorplan
from pipelines.localize.features import (
    Keypoints,
    describe,
    detect,
    detect_and_describe,
    query_detectors,
    unit,
)
from pipelines.localize.mapdata import STAGE, LocalMap, write_map
from pipelines.localize.planes import segment_planes, wall_planes
from pipelines.localize.retrieval import train_vocabulary, vlad
from pipelines.localize.triangulate import triangulate

INPUTS = (Input(SCAN), Input(floorplan.STAGE_DIR, optional=True))  # walls as map planes
OUTPUTS = (STAGE,)


def select_frames(scan: Scan, stride: int, offset: int) -> list[int]:
    """Rows of the frames whose id % stride == offset."""
    if stride < 1 or not 0 <= offset < stride:
        raise BadInputError(
            "--set", f"frame_stride must be ≥ 1 and 0 ≤ frame_offset < frame_stride, got {stride}, {offset}"
        )
    rows = np.flatnonzero(scan.frame_ids % stride == offset).tolist()
    if not rows:
        raise BadInputError(scan.root / FRAMES_PARQUET, f"no frame id % {stride} == {offset}")
    return rows


def lift_keypoints(
    xy: np.ndarray, depth: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray, config: dict
) -> tuple[np.ndarray, np.ndarray]:
    """World points of keypoints with valid depth off depth edges: (kept indices, (M, 3) points)."""
    h, w = depth.shape
    u = np.clip(np.rint(xy[:, 0]).astype(int), 1, w - 2)
    v = np.clip(np.rint(xy[:, 1]).astype(int), 1, h - 2)
    off = np.array([-1, 0, 1])
    patch = depth[(v[:, None] + off)[:, :, None], (u[:, None] + off)[:, None, :]].reshape(len(u), 9)
    z = depth[v, u]
    valid = np.isfinite(patch) & (patch > 0)
    lo = np.where(valid, patch, np.inf).min(axis=1)
    hi = np.where(valid, patch, -np.inf).max(axis=1)
    ok = (
        valid.all(axis=1)
        & (z >= config["min_depth_m"])
        & (z <= config["max_depth_m"])
        & (hi - lo <= config["depth_edge_m"])
    )
    keep = np.flatnonzero(ok)
    pc = camera.backproject(xy[keep].astype(np.float64), z[keep].astype(np.float64))
    return keep, pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


@dataclass(frozen=True)
class Inputs:
    """What build-map reads: the scan, and the floor plan folder (MAP/floorplan) whose walls become map
    planes (None: planes are segmented from the points alone)."""

    scan: Scan
    floorplan: Path | None = None


def run(
    inputs: Inputs,
    out_dir: str | Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Build the localization map of `inputs.scan` into OUT/localize_map/ (skipped when up to date)."""
    progress = progress or SilentProgress()
    scan = inputs.scan
    if not scan.has_rgb:
        raise BadInputError(scan.root / FRAMES_PARQUET, "the map needs colour images (column rgb is empty)")
    source = config["points"] if config["points"] != "auto" else "depth" if scan.has_depth else "triangulate"
    if source == "depth" and not scan.has_depth:
        raise BadInputError(
            scan.root / FRAMES_PARQUET,
            "the map needs depth images to place its points with points = 'depth' (column depth is "
            "empty; points = 'triangulate' or 'auto' triangulates them)",
        )
    lifted = source == "depth"
    rows = select_frames(scan, config["frame_stride"], config["frame_offset"])
    walls_path = None if inputs.floorplan is None else floorplan.WALLS.path(inputs.floorplan)
    use_walls = config["planes"] == "auto" and walls_path is not None and walls_path.is_file()
    read = [scan.root] + ([walls_path] if use_walls else [])
    artifacts = {SCAN: scan.root, floorplan.STAGE_DIR: inputs.floorplan if use_walls else None}
    with StageOutput(out_dir, STAGE, config, inputs=read, artifacts=artifacts, force=force) as st:
        if st.up_to_date:
            return st.result
        timings: dict[str, float] = defaultdict(float)
        kf_frame, kf_pose, kf_kps, descs, pts = [], [], [], [], []
        loop = FrameLoop(
            scan, progress, "map keyframes", config["max_skipped_share"], strict=strict, total=len(rows)
        )
        with loop:
            for frame in loop.frames(rgb=True, depth=lifted, indices=rows):
                t = time.perf_counter()
                if frame.rgb is None or (lifted and frame.depth is None):
                    continue
                gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
                kps, desc = detect_and_describe(gray, config["detector"], config["max_keypoints"])
                t1 = time.perf_counter()
                timings["features"] += t1 - t
                k = len(kf_frame)
                kf_frame.append(frame.frame)
                kf_pose.append(frame.T_world_cam)
                descs.append(desc)  # every keypoint describes the keyframe for retrieval
                if lifted:
                    keep, xyz = lift_keypoints(kps.xy, frame.depth, scan.camera, frame.T_world_cam, config)
                    pts.append((k, kps.subset(keep), xyz, desc[keep]))
                    timings["lift"] += time.perf_counter() - t1
                else:
                    kf_kps.append(kps)  # placed once every keyframe is in (triangulation)
        loop.require(len(kf_frame), problem="no usable keyframe (every selected frame was broken)")
        tri_counts: dict[str, int | float] = {}
        if not lifted:
            t = time.perf_counter()
            tri = triangulate(
                scan.camera, np.stack(kf_pose), [k.xy for k in kf_kps],
                [unit(d, config["detector"]) for d in descs], config,
            )  # fmt: skip
            timings["triangulate"] = time.perf_counter() - t
            tri_counts = tri.counts
            pieces = zip(kf_kps, descs, tri.keep, tri.xyz, strict=True)
            pts = [(k, kps.subset(i), xyz, d[i]) for k, (kps, d, i, xyz) in enumerate(pieces)]
            n = sum(len(x) for x in tri.xyz)
            if n < config["triangulate_min_points"]:
                raise BadInputError(
                    scan.root / FRAMES_PARQUET,
                    f"only {n} map points could be triangulated from {len(kf_frame)} keyframes "
                    f"(triangulate_min_points = {config['triangulate_min_points']}): the keyframes do not "
                    "overlap enough, or the scan needs depth images",
                )
        m = _assemble(scan.camera, config, kf_frame, kf_pose, pts)
        t = time.perf_counter()
        label, planes = [], []
        if use_walls:
            columns = ["wall", "normal", "pps", "start", "end", "z_min", "z_max"]
            walls = floorplan.WALLS.read(walls_path, columns)
            label, planes = wall_planes(m.pt_xyz, walls, config["plane_distance_m"], config["wall_margin_m"])
        else:
            label = np.full(len(m.pt_xyz), -1, np.int32)
        m.pt_plane, m.planes = segment_planes(
            m.pt_xyz, label, planes, config["plane_distance_m"], config["max_planes"],
            config["min_plane_points"], config["plane_cluster_m"],
        )  # fmt: skip
        timings["planes"] = time.perf_counter() - t
        t = time.perf_counter()
        all_unit = unit(np.concatenate(descs), m.descriptor)
        m.vocabulary = train_vocabulary(all_unit, config["vocabulary_words"], config["vocabulary_sample"])
        m.kf_vlad = np.stack([vlad(unit(d, m.descriptor), m.vocabulary) for d in descs])
        timings["vocabulary"] = time.perf_counter() - t
        if config["query_vlads"]:
            t = time.perf_counter()
            m.kf_vlad_query = query_vlads(scan, m, config)
            timings["query_vlads"] = time.perf_counter() - t
        t = time.perf_counter()
        write_map(m, st.dir, config["colmap_export"])
        timings["write"] = time.perf_counter() - t
        st.counts.update({
            "keyframes": len(kf_frame), "skipped_frames": loop.skipped, "points": len(m.pt_xyz),
            "points_on_planes": int((m.pt_plane >= 0).sum()), "planes": len(m.planes),
            "wall_planes": sum(p.source == "floorplan" for p in m.planes),
            "points_source": source, **tri_counts, "detector": m.detector, "descriptor": m.descriptor,
            "fps": loop.fps(len(kf_frame)),
        })  # fmt: skip
        st.timings_s.update({k: round(v, 4) for k, v in timings.items()})
        loop.record(st.timings_s, st.warnings, decode_wait=False)
    return st.result


def query_vlads(scan: Scan, m: LocalMap, config: dict) -> dict[str, np.ndarray]:
    """Per other detector (features.query_detectors), each keyframe's VLAD from that detector's
    keypoints described with the map's descriptor, as a query does: a query is ranked against keyframe
    vectors made the same way, since another detector's keypoints give a different mix of words (a
    second pass over the keyframe images once the vocabulary exists)."""
    out: dict[str, list[np.ndarray]] = {d: [] for d in query_detectors(m.descriptor)}
    rows = np.flatnonzero(np.isin(scan.frame_ids, m.kf_frame)).tolist()
    for frame in scan.iter_frames(indices=rows, depth=False):
        gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
        for detector, vectors in out.items():
            _, desc = describe(gray, detect(gray, detector, config["max_keypoints"]), m.descriptor)
            vectors.append(vlad(unit(desc, m.descriptor), m.vocabulary))
    return {name: np.stack(v) for name, v in out.items()}


def _assemble(
    camera: PinholeCamera,
    config: dict,
    kf_frame: list[int],
    kf_pose: list[np.ndarray],
    pts: list[tuple[int, Keypoints, np.ndarray, np.ndarray]],
) -> LocalMap:
    """One LocalMap from the per-keyframe pieces (points sorted by keyframe; vocabulary filled later)."""
    dim = pts[0][3].shape[1]
    return LocalMap(
        detector=config["detector"],
        descriptor=config["detector"],
        camera=camera,
        kf_frame=np.asarray(kf_frame, np.int64),
        kf_pose=np.stack(kf_pose),
        kf_vlad=np.zeros((len(kf_frame), 0), np.float32),
        vocabulary=np.zeros((0, dim), np.float32),
        pt_keyframe=np.concatenate([np.full(len(k.xy), i, np.int32) for i, k, _, _ in pts]),
        pt_xy=np.concatenate([k.xy for _, k, _, _ in pts]),
        pt_size=np.concatenate([k.size for _, k, _, _ in pts]),
        pt_angle=np.concatenate([k.angle for _, k, _, _ in pts]),
        pt_xyz=np.concatenate([x for _, _, x, _ in pts]),
        pt_plane=np.zeros(0, np.int32),
        pt_desc=np.concatenate([d for _, _, _, d in pts]),
    )
