"""`semmap localize` configuration: the keys of build-map and of query, their defaults (the values that
work on the 7-Scenes kitchen) and named presets. docs/localize.md lists the same keys."""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, NONZERO_SHARE, POSITIVE, SHARE, Param, Range
from pipelines.io.frame_config import READ_CONFIG

DETECTORS = ("sift", "orb", "akaze", "brisk")
MATCHERS = ("nn", "ratio", "coplamatch")

_FRAMES = {
    "frame_stride": Param(
        1, "use the frames whose id % frame_stride == frame_offset (1: every frame)", bounds=AT_LEAST_ONE
    ),
    "frame_offset": Param(0, "see frame_stride", bounds=NON_NEGATIVE),
    **READ_CONFIG,
}

BUILD_CONFIG: dict[str, Param] = {
    **_FRAMES,
    "detector": Param(
        "sift", "keypoint detector of the map; the descriptor is the detector's own", DETECTORS
    ),
    "max_keypoints": Param(2000, "strongest keypoints kept per keyframe", bounds=AT_LEAST_ONE),
    "points": Param(
        "auto",
        "how map points get their 3D position: depth (lifted from the depth images), triangulate "
        "(matched between keyframes and triangulated with the known poses), auto: depth when the scan "
        "has depth images, else triangulate",
        ("auto", "depth", "triangulate"),
    ),
    "min_depth_m": Param(
        0.3,
        "nearest depth of a map point (lifted or triangulated) or of a lifted query keypoint (m)",
        bounds=NON_NEGATIVE,
    ),
    "max_depth_m": Param(
        6.0, "farthest depth of a map point or of a lifted query keypoint (m)", bounds=POSITIVE
    ),
    "depth_edge_m": Param(
        0.05,
        "a keypoint whose 3×3 depth neighbourhood spans more than this (m) is on an edge: not lifted",
        bounds=POSITIVE,
    ),
    "triangulate_neighbours": Param(
        6,
        "triangulation: each keyframe is matched with this many keyframes that look at the same place",
        bounds=AT_LEAST_ONE,
    ),
    "triangulate_view_angle_deg": Param(
        45.0,
        "triangulation: a neighbour's optical axis is within this angle of the keyframe's (deg)",
        bounds=Range(0, 180, lo_open=True),
    ),
    "triangulate_look_at_m": Param(
        2.0,
        "triangulation: neighbours are nearest by the points this far ahead of the cameras (m)",
        bounds=POSITIVE,
    ),
    "triangulate_ratio": Param(
        0.8, "triangulation: Lowe's ratio of the keypoint matches between keyframes", bounds=NONZERO_SHARE
    ),
    "triangulate_epipolar_px": Param(
        4.0,
        "triangulation: largest Sampson distance of a match to the poses' epipolar geometry (px)",
        bounds=POSITIVE,
    ),
    "triangulate_min_angle_deg": Param(
        2.0,
        "triangulation: smallest angle between the widest pair of rays of a point (deg)",
        bounds=NON_NEGATIVE,
    ),
    "triangulate_max_error_px": Param(
        4.0,
        "triangulation: largest reprojection error of a point in each keyframe that keeps it (px)",
        bounds=POSITIVE,
    ),
    "triangulate_min_points": Param(
        100,
        "triangulation: fewer map points than this and the scan is refused (keyframes do not overlap)",
        bounds=AT_LEAST_ONE,
    ),
    "vocabulary_words": Param(
        64, "VLAD vocabulary size (k-means over the map descriptors)", bounds=AT_LEAST_ONE
    ),
    "vocabulary_sample": Param(50000, "descriptors sampled to train the vocabulary", bounds=AT_LEAST_ONE),
    "query_vlads": Param(
        True,
        "also a VLAD vector per keyframe for each other detector's keypoints described with the map's "
        "descriptor: queries of that detector are retrieved against those",
    ),
    "planes": Param(
        "auto",
        "auto: floor-plan walls (MAP/floorplan/walls.parquet) when present, then Open3D segmentation of "
        "the remaining points; segment: segmentation only",
        ("auto", "segment"),
    ),
    "plane_distance_m": Param(
        0.02,
        "a map point (or lifted query keypoint) belongs to a plane within this distance (m)",
        bounds=POSITIVE,
    ),
    "wall_margin_m": Param(
        0.1, "a point belongs to a floor-plan wall within this margin of its extent (m)", bounds=NON_NEGATIVE
    ),
    "max_planes": Param(40, "most planes segmented from the map points", bounds=NON_NEGATIVE),
    "min_plane_points": Param(150, "fewest map points of a segmented plane", bounds=AT_LEAST_ONE),
    "plane_cluster_m": Param(
        0.15, "segmented planes are split into connected patches at gaps wider than this (m)", bounds=POSITIVE
    ),
    "colmap_export": Param(True, "also write the map as a COLMAP binary model (MAP/localize_map/colmap/)"),
}

# how query keypoints are lifted with the query's depth and grouped into planes: the map's rules
_QUERY_DEPTH_KEYS = ("min_depth_m", "max_depth_m", "depth_edge_m", "plane_distance_m", "plane_cluster_m")

QUERY_CONFIG: dict[str, Param] = {
    **_FRAMES,
    "detector": Param("sift", "keypoint detector of the queries (set by --detector)", DETECTORS),
    "matcher": Param("coplamatch", "2D–3D matcher (set by --matcher)", MATCHERS),
    "adapt_keypoints": Param(
        False, "re-estimate scale and orientation the map descriptor's way (upper bound; --adapt-keypoints)"
    ),
    "max_keypoints": Param(2000, "strongest query keypoints kept", bounds=AT_LEAST_ONE),
    "top_k": Param(5, "keyframes retrieved by VLAD similarity", bounds=AT_LEAST_ONE),
    "ratio": Param(
        0.8, "Lowe's ratio of the `ratio` matcher (best / second-best distance)", bounds=NONZERO_SHARE
    ),
    "min_matches": Param(12, "fewer 2D–3D correspondences than this: not localized", bounds=AT_LEAST_ONE),
    "min_inliers": Param(20, "fewer pose inliers than this: not localized", bounds=AT_LEAST_ONE),
    "min_inlier_ratio": Param(
        0.15, "a smaller share of pose inliers among the correspondences: not localized", bounds=SHARE
    ),
    "pnp_max_error_px": Param(
        8.0,
        "RANSAC reprojection threshold of the absolute pose (px) for query keypoints of another detector "
        "than the map's (they sit a few pixels from the map's keypoints)",
        bounds=POSITIVE,
    ),
    "pnp_same_detector_error_px": Param(
        2.0, "the same threshold for query keypoints of the map's own detector (px)", bounds=POSITIVE
    ),
    # CoplaMatch
    "plane_min_points": Param(
        12, "CoplaMatch: a keyframe's plane needs this many map points", bounds=AT_LEAST_ONE
    ),
    "seed_ratio": Param(
        0.9,
        "CoplaMatch: relaxed ratio test of the tentative matches that seed a plane's homography",
        bounds=NONZERO_SHARE,
    ),
    "homography_error_px": Param(
        6.0, "CoplaMatch: RANSAC threshold of a plane's homography (px)", bounds=POSITIVE
    ),
    "homography_min_inliers": Param(
        12, "CoplaMatch: fewest tentative inliers of a plane hypothesis", bounds=AT_LEAST_ONE
    ),
    "homography_iters": Param(
        2000, "CoplaMatch: RANSAC iterations per plane hypothesis", bounds=AT_LEAST_ONE
    ),
    "guided_radius_px": Param(
        4.0,
        "CoplaMatch: a query keypoint within this radius of a plane point's mapped pixel is a candidate",
        bounds=POSITIVE,
    ),
    "guided_min_similarity": Param(
        0.5,
        "CoplaMatch: weak floor on descriptor similarity (cosine, 0..1) of a guided candidate",
        bounds=SHARE,
    ),
    "min_seed_support": Param(
        8,
        "CoplaMatch: the pose must agree with this many ratio-test matches, else not localized",
        bounds=NON_NEGATIVE,
    ),
    "query_planes": Param(
        "auto",
        "CoplaMatch: depth: planes segmented from the query's depth (each map plane is paired with the "
        "query planes its matches fall in); homography: each plane hypothesis claims its own query "
        "region; auto: depth when the queries have depth images",
        ("auto", "depth", "homography"),
    ),
    "query_max_planes": Param(
        12, "CoplaMatch: most planes segmented from a query's depth", bounds=NON_NEGATIVE
    ),
    "query_min_plane_points": Param(
        20, "CoplaMatch: fewest query keypoints of a query plane", bounds=AT_LEAST_ONE
    ),
    **{k: BUILD_CONFIG[k] for k in _QUERY_DEPTH_KEYS},
}

BUILD_PRESETS: dict[str, dict] = {
    "default": {},
    "fast": {"max_keypoints": 1000, "vocabulary_words": 32, "colmap_export": False, "query_vlads": False},
}

QUERY_PRESETS: dict[str, dict] = {
    "default": {},
    "fast": {"max_keypoints": 1000, "top_k": 3},
    "plain": {"matcher": "ratio"},
}
