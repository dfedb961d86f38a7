"""`semmap objects --backend boxes` configuration: every key with its default and what it does, and the
named presets (`ltc`, the method; `naive`, the baseline it is measured against). docs/objects.md lists
the same keys.

Lengths in metres, angles in degrees (keys ending in `_deg`), pixel areas at 640×480 (scaled with the
image). The defaults were tuned on synthetic scans of seeds ≥ 10 (the benchmark uses seeds 0–2).
"""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, SHARE, Param, Range
from pipelines.io.frame_config import READ_CONFIG

BACKEND_BOXES = "boxes"
BACKEND_VOXELS = "voxels"  # Voxeland; its keys: pipelines/objects/voxels/voxels_config.py

CONFIG: dict[str, Param] = {
    "backend": Param(
        BACKEND_BOXES,
        "object map primitive (boxes: LTC-Mapping; voxels: Voxeland)",
        (BACKEND_BOXES, BACKEND_VOXELS),
    ),
    # detections used (issue item 1)
    "score_min": Param(
        0.3, "thing detections with a lower score are not mapped (they still count as seen)", bounds=SHARE
    ),
    "min_points": Param(
        30, "fewest valid depth points of a detection's mask for a 3D observation", bounds=AT_LEAST_ONE
    ),
    "target_points": Param(
        1200, "the mask is sampled at a stride giving about this many depth points", bounds=AT_LEAST_ONE
    ),
    "min_depth_m": Param(0.3, "nearest depth used (m)", bounds=NON_NEGATIVE),
    "max_depth_m": Param(5.0, "farthest depth used (m)", bounds=POSITIVE),
    "depth_gap_m": Param(
        0.12,
        "neighbouring mask samples whose depths differ by more (m; + 3 % of the depth) are apart; the"
        " part holding the mask's core is the object, the others background or occluders it bled onto",
        bounds=POSITIVE,
    ),
    "erode_px": Param(
        3,
        "masks are eroded by this many pixels (at most ¼ of their radius) before sampling",
        bounds=NON_NEGATIVE,
    ),
    "core_fraction": Param(
        0.3,
        "mask pixels deeper inside than this share of its radius are the core, whose depths are the object's",
        bounds=SHARE,
    ),
    "floor_margin_m": Param(
        0.04,
        "points this close above the floor are dropped (mask bleed onto the floor, m)",
        bounds=NON_NEGATIVE,
    ),
    "trim_quantile": Param(
        0.02, "box extents are the [q, 1 − q] quantiles of the points (outliers)", bounds=Range(0, 0.5)
    ),
    "max_size_m": Param(
        4.0, "observations with a longer box side are dropped (merged segments, m)", bounds=POSITIVE
    ),
    "min_size_m": Param(0.02, "box sides are at least this long (m)", bounds=NON_NEGATIVE),
    # corner visibility flags
    "visibility": Param(True, "corner visibility flags (false: every corner counts as observed; naive)"),
    "border_px": Param(
        3,
        "a corner within this many pixels of the image edge, or a mask within it, is cut",
        bounds=NON_NEGATIVE,
    ),
    "occluded_share": Param(
        0.25,
        "a side of the silhouette with nearer depth just outside along this share of it is occluded",
        bounds=SHARE,
    ),
    "occlusion_margin_m": Param(
        0.08,
        "a corner is occluded when the measured depth is this much nearer (m; + 3 % of depth)",
        bounds=NON_NEGATIVE,
    ),
    "far_face_share": Param(
        0.15,
        "the far face along a box axis counts as observed only when this share of the points lies deeper"
        " behind the near face than far_face_depth_m (a side or the top was measured); else it is hidden"
        " behind the visible face (self-occlusion)",
        bounds=SHARE,
    ),
    "far_face_depth_m": Param(
        0.06, "…deeper than this (m; + 3 % of the distance; at least ¼ of the extent)", bounds=NON_NEGATIVE
    ),
    # pose uncertainty
    "pose_sigma": Param(
        [0.03, 1.5], "[m, deg] isotropic pose noise for frames without pose_cov", bounds=NON_NEGATIVE
    ),
    "weight_sigma_m": Param(
        0.05,
        "position noise at which an observation weighs 1/2 in the fusion: weight = s² / (s² + σ²), σ the"
        " pose error propagated to the object (m)",
        bounds=POSITIVE,
    ),
    # association (issue item 2)
    "association": Param(
        "corners",
        "corners: mean distance of corners observed in both, and 3D IoU (LTC-Mapping); iou: 3D IoU only",
        ("corners", "iou"),
    ),
    "gate_same_class_m": Param(
        1.0, "largest corner distance to a map object of the same class (m)", bounds=POSITIVE
    ),
    "gate_other_class_m": Param(
        0.5, "largest corner distance to a map object of another class (m)", bounds=NON_NEGATIVE
    ),
    "gate_other_class_scale": Param(
        0.5, "the corner gate to a map object of another class is scaled by this", bounds=NON_NEGATIVE
    ),
    "gate_min_m": Param(0.1, "the corner gate is this (m) + …", bounds=NON_NEGATIVE),
    "gate_size_factor": Param(0.3, "… this × the smaller box's half diagonal + …", bounds=NON_NEGATIVE),
    "gate_pose_sigmas": Param(
        2.0, "… this many σ of the pose error propagated to the object (capped as below)", bounds=NON_NEGATIVE
    ),
    "assoc_iou_min": Param(
        0.2,
        "boxes of compatible classes overlapping by this 3D IoU are associated whatever their corners",
        bounds=SHARE,
    ),
    "assoc_inside_min": Param(
        0.6,
        "…and so is an observation of a compatible class with this share of its volume in the object",
        bounds=SHARE,
    ),
    # fusion
    "partial_tol_m": Param(
        0.05,
        "an observed face ending this far (+2σ of the pose) inside the object's extent is a partial view"
        " (its flags missed a cut): not averaged in; a face beyond an observed one by as much moves it (m)",
        bounds=NON_NEGATIVE,
    ),
    "weight_cap": Param(
        8.0, "fusion weights saturate here: the map keeps following new observations", bounds=POSITIVE
    ),
    "yaw_weight_cap": Param(10.0, "the same for the yaw", bounds=POSITIVE),
    "semantic_fusion": Param(
        "dirichlet",
        "dirichlet: class evidence counts (the mean of the probability vectors); bayes: recursive Bayes"
        " with a uniform-mix transition",
        ("dirichlet", "bayes"),
    ),
    "dirichlet_prior": Param(
        0.1, "total Dirichlet prior mass, spread uniformly over the K+1 entries", bounds=POSITIVE
    ),
    "bayes_mix": Param(
        0.1, "uniform-mix weight of the Bayes transition (pipelines.core.categorical)", bounds=SHARE
    ),
    # duplicate merging (issue item 3)
    "merge": Param(True, "merge duplicate map objects (partial views of one object)"),
    "merge_every": Param(10, "frames between merging passes (and one at the end)", bounds=AT_LEAST_ONE),
    "merge_overlap": Param(
        0.5,
        "merge when the shared volume is this share of the smaller box (one inside the other)",
        bounds=SHARE,
    ),
    "merge_iou": Param(0.25, "…or when the 3D IoU is at least this", bounds=SHARE),
    "merge_gap_m": Param(
        0.1,
        "…or when the boxes are this close and each is cut (unobserved) on the side facing the other",
        bounds=NON_NEGATIVE,
    ),
    "merge_class_min": Param(
        0.5,
        "class compatibility needed to merge: Bhattacharyya coefficient of the two distributions",
        bounds=SHARE,
    ),
    # non-detection and existence (issue item 4)
    "nondetection": Param(True, "non-detections of objects that should be visible lower their existence"),
    "expect_area_px": Param(
        800, "an object is expected to be detected when it covers at least this area", bounds=NON_NEGATIVE
    ),
    "expect_inside": Param(0.5, "…lies at least this share inside the image", bounds=SHARE),
    "expect_visible": Param(
        0.5,
        "…and this share of its rays reaches it (no nearer depth, not ending in a smaller object)",
        bounds=SHARE,
    ),
    "expect_range_m": Param(4.0, "…and is at most this far (m)", bounds=POSITIVE),
    "seen_iou": Param(
        0.3, "a detection of any score overlapping the projected box by this 2D IoU: seen", bounds=SHARE
    ),
    "seen_class_min": Param(
        0.0,
        "…if its class distribution overlaps the object's by this Bhattacharyya coefficient (0: any class)",
        bounds=SHARE,
    ),
    "existence_prior": Param(
        0.2,
        "existence probability of an object before its first detection",
        bounds=Range(0, 1, lo_open=True, hi_open=True),
    ),
    "false_detection_rate": Param(
        0.05,
        "chance per view of a detection at an empty place (the likelihood of a hit when absent)",
        bounds=SHARE,
    ),
    "detection_prior": Param(
        [2.0, 1.0],
        "Beta prior (hits, misses) of an object's own detection rate, learnt per object",
        bounds=POSITIVE,
    ),
    "detection_rate_range": Param(
        [0.2, 0.7], "the learnt detection rate is clipped to this range", bounds=SHARE
    ),
    "change_prior": Param(
        0.2,
        "probability that an earlier session's object moved or left before this one (its existence starts"
        " at most at 1 − this)",
        bounds=SHARE,
    ),
    "confirmed_miss_weight": Param(
        0.3,
        "weight of a miss of an earlier session's object once detected again in this one (objects move"
        " between visits, not while the robot looks)",
        bounds=NON_NEGATIVE,
    ),
    "existence_max": Param(
        0.995,
        "existence saturates here, so a few misses can still remove an object",
        bounds=Range(0, 1, lo_open=True, hi_open=True),
    ),
    "remove_below": Param(0.3, "objects whose existence falls below this are removed", bounds=SHARE),
    # output
    "min_observations": Param(
        3, "objects fused from fewer detections are not written (unconfirmed)", bounds=AT_LEAST_ONE
    ),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "ltc": {},
    # The baseline of the benchmark: boxes averaged and associated by 3D IoU only, no corner flags, no
    # duplicate merging, no non-detections (a static-world map).
    "naive": {"association": "iou", "visibility": False, "merge": False, "nondetection": False},
}
DEFAULT_PRESET = "ltc"
