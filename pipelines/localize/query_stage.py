"""The `localize` stage (`semmap localize query MAP QUERIES OUT`): each query image is localized against
the map — keypoints of the query's detector described with the map's descriptor, VLAD retrieval of
the top-k keyframes, 2D–3D matching (nn, ratio or coplamatch), pose by pycolmap — and gets a status:
localized or not, with the reason. The queries' poses in frames.parquet are never read here."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput
from pipelines.io.frames import FrameLoop, skipped_warnings, tick
from pipelines.io.inputs import SCAN, Input
from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.localize import MAP_JSON, POSES, QUERY_DIR, QUERY_STEPS
from pipelines.localize.build_map_stage import lift_keypoints, select_frames
from pipelines.localize.features import (
    comparable,
    describe,
    detect_and_describe,
    query_keypoints,
    unit,
)
from pipelines.localize.mapdata import STAGE as MAP_STAGE
from pipelines.localize.mapdata import LocalMap, load_map, map_dir
from pipelines.localize.matchers import Candidates, Matches, Similarity, match_coplamatch, match_nn
from pipelines.localize.planes import segment_planes
from pipelines.localize.pose import estimate_pose, select_pose, unique_count
from pipelines.localize.retrieval import rank, vlad

STAGE = QUERY_DIR
INPUTS = (Input(MAP_STAGE), Input(SCAN))  # the map, and the queries (a scan)
OUTPUTS = (STAGE,)


@dataclass
class QueryResult:
    """One query's outcome; T_world_cam None when not localized."""

    frame: int
    localized: bool = False
    reason: str = ""
    T_world_cam: np.ndarray | None = None
    keypoints: int = 0
    matches: int = 0
    inliers: int = 0
    planes: int = 0
    retrieved: list[int] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=lambda: dict.fromkeys(QUERY_STEPS, 0.0))


class Localizer:
    """A loaded map and the query configuration: `localize(gray, frame)` for one image."""

    def __init__(self, m: LocalMap, camera: PinholeCamera, config: dict):
        self.map = m
        self.camera = camera
        self.config = config
        self.start = m.kf_start
        # keyframe vectors made from this query detector's keypoints when the map has them (adapted
        # keypoints keep their detector's positions, hence mostly its words)
        self.kf_vlad = m.kf_vlad_query.get(config["detector"], m.kf_vlad)
        # keypoints of the map's own detector sit on the map's keypoints; another detector's a few px off
        same = config["detector"] == m.detector
        self.pnp_error_px = config["pnp_same_detector_error_px" if same else "pnp_max_error_px"]

    def localize(self, gray: np.ndarray, frame: int = 0, depth: np.ndarray | None = None) -> QueryResult:
        """Localize one grey image; `depth` (metres, 0 invalid), when given, only segments the query's
        planes for CoplaMatch."""
        c, m = self.config, self.map
        r = QueryResult(frame)
        cv2.setRNGSeed(0)  # OpenCV's RANSACs: the same result whatever ran before
        t = time.perf_counter()
        if c["detector"] == m.descriptor and not c["adapt_keypoints"]:
            kps, desc = detect_and_describe(gray, c["detector"], c["max_keypoints"])  # one pass
            t = tick(r.times, "detect", t)
        else:
            kps = query_keypoints(gray, c["detector"], c["max_keypoints"], c["adapt_keypoints"])
            t = tick(r.times, "detect", t)
            kps, desc = describe(gray, kps, m.descriptor)
            t = tick(r.times, "describe", t)
        r.keypoints = len(kps)
        if len(kps) < c["min_matches"]:
            r.reason = (
                f"too few keypoints ({len(kps)} < min_matches {c['min_matches']}): blank or textureless image"
            )
            return r
        q_region = None
        if depth is not None and c["matcher"] == "coplamatch":
            q_region = query_planes(kps.xy, depth, self.camera, c)
            t = tick(r.times, "query_planes", t)
        dq = unit(desc, m.descriptor)
        order, _ = rank(vlad(dq, m.vocabulary), self.kf_vlad, c["top_k"])
        r.retrieved = [int(m.kf_frame[k]) for k in order]
        rows = np.concatenate([np.arange(self.start[k], self.start[k + 1]) for k in order])
        cand = Candidates(rows, m.pt_keyframe[rows], m.pt_plane[rows], m.pt_xy[rows], m.unit_desc[rows])
        t = tick(r.times, "retrieval", t)
        sim = Similarity(dq @ cand.desc.T)
        if c["matcher"] == "coplamatch":
            matches = match_coplamatch(sim, kps.xy, cand, c, q_region)
        else:
            matches = match_nn(sim, cand, c["ratio"] if c["matcher"] == "ratio" else None)
        r.matches, r.planes = len(matches.query), matches.hypotheses
        t = tick(r.times, "match", t)
        self._pose(r, kps.xy, cand, matches)
        tick(r.times, "pose", t)
        return r

    def _pose(self, r: QueryResult, q_xy: np.ndarray, cand: Candidates, matches: Matches) -> None:
        """Pose from the correspondences, and the checks that refuse a confident wrong pose."""
        c = self.config
        if r.matches < c["min_matches"]:
            extra = " (no plane homography found)" if c["matcher"] == "coplamatch" and r.planes == 0 else ""
            r.reason = f"too few matches ({r.matches} < min_matches {c['min_matches']}){extra}"
            return
        xy = q_xy[matches.query]
        xyz = self.map.pt_xyz[cand.point[matches.cand]]
        support = None
        if c["matcher"] == "coplamatch":
            planes = [matches.group == h for h in range(matches.hypotheses)]
            est, support = select_pose(
                xy,
                xyz,
                matches.query,
                planes,
                matches.seed,
                self.camera,
                self.pnp_error_px,
                c["homography_min_inliers"],
            )
        else:
            est = estimate_pose(xy, xyz, self.camera, self.pnp_error_px)
        if est is None:
            r.reason = "pose estimation failed (RANSAC found no pose)"
            return
        r.inliers = unique_count(matches.query, est.inliers)
        ratio = r.inliers / max(unique_count(matches.query, np.ones(len(xy), bool)), 1)
        if r.inliers < c["min_inliers"]:
            r.reason = f"too few pose inliers ({r.inliers} < min_inliers {c['min_inliers']})"
            return
        if ratio < c["min_inlier_ratio"]:
            r.reason = f"inlier ratio {ratio:.2f} < min_inlier_ratio {c['min_inlier_ratio']}"
            return
        if support is not None and support < c["min_seed_support"]:
            need = c["min_seed_support"]
            r.reason = f"pose agrees with only {support} ratio-test matches (< min_seed_support {need})"
            return
        r.localized, r.T_world_cam, r.reason = True, est.T_world_cam, "localized"


def query_planes(xy: np.ndarray, depth: np.ndarray, camera: PinholeCamera, config: dict) -> np.ndarray:
    """A plane id per query keypoint (−1 none): keypoints lifted with the query's depth (the map's
    depth rules) and segmented into connected planar patches the map's way, in the camera frame."""
    keep, xyz = lift_keypoints(xy, depth, camera, np.eye(4), config)
    label, _ = segment_planes(
        xyz, np.full(len(xyz), -1, np.int32), [], config["plane_distance_m"], config["query_max_planes"],
        config["query_min_plane_points"], config["plane_cluster_m"],
    )  # fmt: skip
    out = np.full(len(xy), -1, np.int32)
    out[keep] = label
    return out


def check_compatible(m: LocalMap, map_path: Path, config: dict) -> None:
    """Refuse a query configuration whose descriptors cannot be compared with the map's."""
    where = MAP_JSON.path(map_dir(map_path))
    if not comparable(m.descriptor, config["detector"]):
        raise BadInputError(
            where,
            f"the map's {m.descriptor} descriptor cannot be computed at {config['detector']} keypoints, so "
            f"{config['detector']} queries cannot be compared with this map (build it with sift, orb or "
            "brisk)",
        )
    if config["adapt_keypoints"] and m.descriptor != "sift":
        raise BadInputError(
            where, f"--adapt-keypoints adapts to SIFT; this map's descriptor is {m.descriptor}"
        )


def uses_query_depth(config: dict, queries: Scan) -> bool:
    """Whether CoplaMatch segments the query planes from the queries' depth (`query_planes`); refuses
    `depth` for queries without depth images."""
    if config["matcher"] != "coplamatch" or config["query_planes"] == "homography":
        return False
    if config["query_planes"] == "depth" and not queries.has_depth:
        raise BadInputError(
            queries.root / FRAMES_PARQUET, "query_planes = depth needs depth images (column depth is empty)"
        )
    return queries.has_depth


@dataclass(frozen=True)
class Inputs:
    """What localize reads: the map (MAP/localize_map of build-map, or its MAP) and the query scan."""

    localize_map: Path
    queries: Scan


def run(
    inputs: Inputs,
    out_dir: str | Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Localize the selected frames of `inputs.queries` against the map; OUT/localize/poses.parquet."""
    progress = progress or SilentProgress()
    map_path, queries = Path(inputs.localize_map), inputs.queries
    m = load_map(map_path)
    check_compatible(m, map_path, config)
    if not queries.has_rgb:
        raise BadInputError(queries.root / FRAMES_PARQUET, "queries need colour images (column rgb is empty)")
    rows = select_frames(queries, config["frame_stride"], config["frame_offset"])
    folder = map_dir(map_path)
    artifacts = {MAP_STAGE: folder, SCAN: queries.root}
    with StageOutput(
        out_dir, STAGE, config, inputs=[folder, queries.root], artifacts=artifacts, force=force
    ) as st:
        if st.up_to_date:
            return st.result
        loc = Localizer(m, queries.camera, config)
        results: list[QueryResult] = []
        use_depth = uses_query_depth(config, queries)
        loop = FrameLoop(
            queries, progress, "queries", config["max_skipped_share"], strict=strict, total=len(rows)
        )
        with loop:
            for frame in loop.frames(rgb=True, depth=use_depth, indices=rows):
                if frame.rgb is None:
                    results.append(QueryResult(frame.frame, reason="no image"))
                else:
                    gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
                    results.append(loc.localize(gray, frame.frame, frame.depth if use_depth else None))
        POSES.write(poses_table(results), st.dir)
        times = np.array([sum(r.times.values()) for r in results]) if results else np.zeros(1)
        st.counts.update({
            "queries": len(results), "localized": sum(r.localized for r in results),
            "skipped_frames": loop.skipped, "detector": config["detector"],
            "descriptor": m.descriptor, "matcher": config["matcher"],
            "adapt_keypoints": config["adapt_keypoints"], "query_depth": use_depth,
            "median_time_s": round(float(np.median(times)), 4),
        })  # fmt: skip
        for s in QUERY_STEPS:
            st.timings_s[s] = round(sum(r.times[s] for r in results), 4)
        st.warnings.extend(skipped_warnings(queries))
    return st.result


def poses_table(results: list[QueryResult]) -> pa.Table:
    return pa.Table.from_pylist([
        {
            "frame": r.frame, "localized": r.localized, "reason": r.reason,
            "T_world_cam": None if r.T_world_cam is None else r.T_world_cam.reshape(-1).tolist(),
            "keypoints": r.keypoints, "matches": r.matches, "inliers": r.inliers, "planes": r.planes,
            "retrieved": r.retrieved, "time_s": sum(r.times.values()),
            **{f"time_{s}_s": r.times[s] for s in QUERY_STEPS},
        }
        for r in results
    ], schema=POSES.schema)  # fmt: skip
