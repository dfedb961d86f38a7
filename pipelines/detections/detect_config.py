"""`semmap detect` configuration: every key with its default (the value that works on the 7-Scenes kitchen
and the TUM office frames) and what it does, and the named presets. docs/detect.md lists the same keys."""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, NONZERO_SHARE, POSITIVE, SHARE, Param
from pipelines.io.frame_config import READ_CONFIG

CONFIG: dict[str, Param] = {
    # detector
    "score_min": Param(
        0.3, "detections scoring lower (objectness × top class score) are dropped", bounds=SHARE
    ),
    "nms_iou": Param(
        0.45,
        "per-class NMS: a box overlapping a better one of its class by more IoU is dropped",
        bounds=NONZERO_SHARE,
    ),
    "max_detections": Param(100, "most detections kept per frame (the best-scoring)", bounds=AT_LEAST_ONE),
    "batch": Param(1, "frames preprocessed, run and decoded together", bounds=AT_LEAST_ONE),
    "input_size": Param(
        0,
        "square model input side (px); 0: the model's own (fixed in the shipped files)",
        bounds=NON_NEGATIVE,
    ),
    "threads": Param(0, "onnxruntime intra-op threads; 0: one per physical core", bounds=NON_NEGATIVE),
    "device": Param("cpu", "onnxruntime execution provider", ("cpu",)),
    # instance masks from depth
    "mask": Param(
        "depth",
        "depth: the object's pixels in its box, grown from its depth mode; box: the whole box (also the"
        " fallback for frames without depth)",
        ("depth", "box"),
    ),
    "mask_min_depth_m": Param(0.2, "nearest depth used for masks (m)", bounds=NON_NEGATIVE),
    "mask_max_depth_m": Param(8.0, "farthest depth used for masks (m)", bounds=POSITIVE),
    "mask_min_valid": Param(
        0.1, "boxes with a smaller share of valid depth pixels get the box as mask", bounds=SHARE
    ),
    "mask_bin_m": Param(
        0.05, "bin of the depth histogram whose mode is the object's depth (m)", bounds=POSITIVE
    ),
    "mask_near_share": Param(
        0.5,
        "the object's depth is the nearest histogram peak holding this share of the strongest one",
        bounds=NONZERO_SHARE,
    ),
    "mask_centre_sigma": Param(
        0.25,
        "pixels count in the histogram by a Gaussian of this std (× box side) around the box centre",
        bounds=POSITIVE,
    ),
    "mask_jump_rel": Param(
        0.04,
        "neighbours whose depths differ by more than this share of the nearer one are not continuous",
        bounds=POSITIVE,
    ),
    "mask_extent_ratio": Param(
        1.0,
        "the mask keeps depths within this many box widths (in metres at the mode) of the mode",
        bounds=POSITIVE,
    ),
    "mask_min_extent_m": Param(0.15, "the smallest such depth band (m)", bounds=POSITIVE),
    "mask_seed_share": Param(
        0.2,
        "depth-continuous regions are kept when they hold this share of the best one's mode pixels",
        bounds=NONZERO_SHARE,
    ),
    "mask_min_fill": Param(
        0.05, "a depth mask covering less of its box than this falls back to the box", bounds=SHARE
    ),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "default": {},
    "recall": {"score_min": 0.1},  # more, weaker detections: for the spatio-temporal refinement to fuse
    "box-masks": {"mask": "box"},
}
