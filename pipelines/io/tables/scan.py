"""The scan folder's own files (format `semmap-scan/1`, docs/scan-format.md): scan.json, frames.parquet,
detections.parquet with its masks/ folder, and the gt/ folder (its files: tables/gt.py)."""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import ColumnTypes, FileName, Table

FORMAT = "semmap-scan/1"
SCAN_JSON = FileName("scan.json")  # read and written by io/scan_format.ScanMeta
GT_DIR = "gt"
MASKS_DIR = "masks"  # detection masks, next to their table (io/masks.py names the files)
REFINE_DIR = "detections"  # OUT/detections/: the refined DETECTIONS of `semmap refine-detections`


def is_string(t: pa.DataType) -> bool:
    return pa.types.is_string(t) or pa.types.is_large_string(t)


def is_number(t: pa.DataType) -> bool:
    return pa.types.is_floating(t) or pa.types.is_integer(t)


def is_number_list(t: pa.DataType) -> bool:
    is_list = pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t)
    return is_list and is_number(t.value_type)


FRAMES = Table(
    "frames.parquet",
    schema=pa.schema(
        [
            pa.field("frame", pa.int32(), nullable=False),
            pa.field("timestamp", pa.float64(), nullable=False),
            pa.field("rgb", pa.string(), nullable=True),  # null: a frame without image (detection-only)
            pa.field("depth", pa.string(), nullable=True),
            pa.field("T_world_cam", pa.list_(pa.float64(), 16), nullable=False),
            pa.field("pose_cov", pa.list_(pa.float64(), 36), nullable=True),
        ]
    ),
    # an all-null optional column may have the null type
    column_types={
        "frame": (pa.types.is_integer, "integer"),
        "timestamp": (is_number, "number"),
        "rgb": (lambda t: is_string(t) or pa.types.is_null(t), "string"),
        "depth": (lambda t: is_string(t) or pa.types.is_null(t), "string"),
        "T_world_cam": (is_number_list, "list of numbers"),
        "pose_cov": (lambda t: is_number_list(t) or pa.types.is_null(t), "list of numbers"),
    },
)

DETECTIONS_COLUMN_TYPES: ColumnTypes = {
    "frame": (pa.types.is_integer, "integer"),
    "det": (pa.types.is_integer, "integer"),
    "label": (is_string, "string"),
    "label_index": (pa.types.is_integer, "integer"),
    "score": (is_number, "number"),
    "probs": (is_number_list, "list of numbers"),
    "box": (is_number_list, "list of numbers"),
    "mask": (is_string, "string"),
    "kind": (is_string, "string"),
}
# detections.parquet (docs/detections-format.md): things and stuff of a panoptic detector per frame, in
# a scan or in OUT/detections (refine-detections, which appends the int32 `track` and `source_det`).
# Read and written as numpy columns by io/detections.py.
DETECTIONS = Table(
    "detections.parquet",
    schema=pa.schema(
        [
            pa.field("frame", pa.int32(), nullable=False),
            pa.field("det", pa.int32(), nullable=False),
            pa.field("label", pa.string(), nullable=False),
            pa.field("label_index", pa.int32(), nullable=False),
            pa.field("score", pa.float32(), nullable=False),
            pa.field("probs", pa.list_(pa.float32()), nullable=False),
            pa.field("box", pa.list_(pa.float32(), 4), nullable=False),
            pa.field("mask", pa.string(), nullable=False),
            pa.field("kind", pa.string(), nullable=False),
        ]
    ),
    column_types=DETECTIONS_COLUMN_TYPES,
)
