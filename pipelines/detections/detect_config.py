"""`semmap detect` configuration: every key with its default (the value that works on the 7-Scenes kitchen
and the TUM office frames) and what it does, and the named presets. docs/detect.md lists the same keys."""

from __future__ import annotations

from collections.abc import Callable

from pipelines.errors import ConfigError
from pipelines.io.config import Param
from pipelines.io.scan_reader import READ_CONFIG

CONFIG: dict[str, Param] = {
    # detector
    "score_min": Param(0.3, "detections scoring lower (objectness × top class score) are dropped"),
    "nms_iou": Param(
        0.45, "per-class NMS: a box overlapping a better one of its class by more IoU is dropped"
    ),
    "max_detections": Param(100, "most detections kept per frame (the best-scoring)"),
    "batch": Param(1, "frames preprocessed, run and decoded together"),
    "input_size": Param(0, "square model input side (px); 0: the model's own (fixed in the shipped files)"),
    "threads": Param(0, "onnxruntime intra-op threads; 0: one per physical core"),
    "device": Param("cpu", "onnxruntime execution provider", ("cpu",)),
    # instance masks from depth
    "mask": Param(
        "depth",
        "depth: the object's pixels in its box, grown from its depth mode; box: the whole box (also the"
        " fallback for frames without depth)",
        ("depth", "box"),
    ),
    "mask_min_depth_m": Param(0.2, "nearest depth used for masks (m)"),
    "mask_max_depth_m": Param(8.0, "farthest depth used for masks (m)"),
    "mask_min_valid": Param(0.1, "boxes with a smaller share of valid depth pixels get the box as mask"),
    "mask_bin_m": Param(0.05, "bin of the depth histogram whose mode is the object's depth (m)"),
    "mask_near_share": Param(
        0.5, "the object's depth is the nearest histogram peak holding this share of the strongest one"
    ),
    "mask_centre_sigma": Param(
        0.25, "pixels count in the histogram by a Gaussian of this std (× box side) around the box centre"
    ),
    "mask_jump_rel": Param(
        0.04, "neighbours whose depths differ by more than this share of the nearer one are not continuous"
    ),
    "mask_extent_ratio": Param(
        1.0, "the mask keeps depths within this many box widths (in metres at the mode) of the mode"
    ),
    "mask_min_extent_m": Param(0.15, "the smallest such depth band (m)"),
    "mask_seed_share": Param(
        0.2, "depth-continuous regions are kept when they hold this share of the best one's mode pixels"
    ),
    "mask_min_fill": Param(0.05, "a depth mask covering less of its box than this falls back to the box"),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "default": {},
    "recall": {"score_min": 0.1},  # more, weaker detections: for the spatio-temporal refinement to fuse
    "box-masks": {"mask": "box"},
}

_RANGES: dict[str, tuple[Callable[[float], bool], str]] = {
    "score_min": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "nms_iou": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "max_detections": (lambda v: v >= 1, "at least 1"),
    "batch": (lambda v: v >= 1, "at least 1"),
    "input_size": (lambda v: v >= 0, "0 or more"),
    "threads": (lambda v: v >= 0, "0 or more"),
    "mask_min_depth_m": (lambda v: v >= 0, "0 or more"),
    "mask_max_depth_m": (lambda v: v > 0, "positive"),
    "mask_min_valid": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "mask_bin_m": (lambda v: v > 0, "positive"),
    "mask_near_share": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "mask_centre_sigma": (lambda v: v > 0, "positive"),
    "mask_jump_rel": (lambda v: v > 0, "positive"),
    "mask_extent_ratio": (lambda v: v > 0, "positive"),
    "mask_min_extent_m": (lambda v: v > 0, "positive"),
    "mask_seed_share": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "mask_min_fill": (lambda v: 0 <= v <= 1, "in [0, 1]"),
}


def check_ranges(config: dict) -> None:
    """ConfigError for the first key whose value is out of its range (types are checked on resolving)."""
    for key, (ok, what) in _RANGES.items():
        if not ok(config[key]):
            raise ConfigError("--set", f"{key} must be {what}, got {config[key]!r}")
