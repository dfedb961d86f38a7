"""`semmap refine-detections` configuration: every key with its default and what it does, and the presets.

Defaults were tuned on synth scans of seeds 10 and 11 (home3, realistic and harsh detectors), never on the
benchmark's seeds 0–2 nor on real data; docs/refine-detections.md lists the same keys and the tuning.
"""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, SHARE, Param
from pipelines.io.frame_config import READ_CONFIG

CONFIG: dict[str, Param] = {
    "direction": Param(
        "both",
        "both: the offline forward–backward refinement (the causal filter run forward and backward in "
        "time, merged per frame, smoothed class posteriors); forward: the paper's causal filter alone",
        ("both", "forward"),
    ),
    # propagation
    "depth": Param(
        "auto",
        "auto: propagate by the plane at each object's median depth when the scan has depth; off: the "
        "rotation-only homography and image bounds only, as for detection-only input",
        ("auto", "off"),
    ),
    "min_depth_pixels": Param(
        20, "fewest valid depth pixels for an object's median depth", bounds=AT_LEAST_ONE
    ),
    # association
    "iou_min": Param(
        0.2,
        "a propagated track and a detection match only with at least this IoU (low, because localization"
        " errors shift propagated boxes by about 10 px between frames)",
        bounds=SHARE,
    ),
    "class_weight": Param(
        0.0,
        "weight of the class-compatibility term (1 − Bhattacharyya coefficient) in the matching cost; "
        "0: class-agnostic matching",
        bounds=NON_NEGATIVE,
    ),
    # class filter
    "transition_mix": Param(
        0.1,
        "uniform mix of the class belief before each update: bounds its certainty, keeps it responsive",
        bounds=SHARE,
    ),
    "likelihood_mix": Param(
        0.0,
        "uniform mix of each detection's distribution before the update (guards against exact zeros)",
        bounds=SHARE,
    ),
    # re-proposal
    "min_hits": Param(2, "matched detections a track needs before it is re-proposed", bounds=NON_NEGATIVE),
    "max_misses": Param(
        4, "frames a track lives (and may be re-proposed) after its last detection", bounds=NON_NEGATIVE
    ),
    "decay": Param(0.8, "confidence factor per frame since the last detection", bounds=SHARE),
    "min_score": Param(
        0.1, "re-proposals whose decayed confidence is below this are not output", bounds=SHARE
    ),
    "min_inside": Param(0.5, "share of the propagated box that must lie inside the image", bounds=SHARE),
    "depth_tol_m": Param(
        0.15, "depth check: allowed |observed − predicted| median depth, fixed part (m)", bounds=NON_NEGATIVE
    ),
    "depth_tol_rel": Param(
        0.1, "depth check: allowed |observed − predicted|, share of the predicted depth", bounds=NON_NEGATIVE
    ),
    "min_depth_valid": Param(
        0.3, "depth check: share of the re-proposal's pixels that need valid depth", bounds=SHARE
    ),
    "duplicate_iou": Param(
        0.5, "re-proposals overlapping an output detection this much are dropped", bounds=SHARE
    ),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "default": {},
    # the paper's causal (online) refinement: each frame sees only the frames before it
    "causal": {"direction": "forward"},
    # ablation (benchmarks/bench_refine.py): what detection-only input with poses gets
    "no-depth": {"depth": "off"},
    # the filter alone: no re-proposals
    "filter-only": {"max_misses": 0},
}
