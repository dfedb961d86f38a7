"""`semmap localize`'s files (docs/artifacts.md, section "localize"): the map of `build-map` in
OUT/localize_map/ (map.json and four tables) and the query poses in OUT/localize/poses.parquet.

The map tables' list widths depend on the map (descriptor bytes, VLAD size), so their schemas give the
value types and the writers fix the widths; keyframes.parquet gains one `vlad_<detector>` column per
extra query detector."""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import JsonDoc, Table

MAP_DIR = "localize_map"  # OUT/localize_map/
MAP_FORMAT = "semmap-localize-map/1"
MAP_JSON = JsonDoc("map.json", indent=2)
KEYFRAMES = Table(
    "keyframes.parquet",
    schema=pa.schema([
        ("keyframe", pa.int32()), ("frame", pa.int64()), ("T_world_cam", pa.list_(pa.float64(), 16)),
        ("vlad", pa.list_(pa.float32())),
    ]),
)  # fmt: skip
POINTS = Table(
    "points.parquet",
    schema=pa.schema([
        ("point", pa.int32()), ("keyframe", pa.int32()), ("u", pa.float32()), ("v", pa.float32()),
        ("size", pa.float32()), ("angle", pa.float32()), ("xyz", pa.list_(pa.float64(), 3)),
        ("plane", pa.int32()), ("descriptor", pa.list_(pa.uint8())),
    ]),
)  # fmt: skip
PLANES = Table(
    "planes.parquet",
    schema=pa.schema([
        ("plane", pa.int32()), ("normal", pa.list_(pa.float64(), 3)), ("d", pa.float64()),
        ("source", pa.string()), ("wall", pa.int32()), ("points", pa.int32()),
    ]),
)  # fmt: skip
VOCABULARY = Table(
    "vocabulary.parquet", schema=pa.schema([("word", pa.int32()), ("centre", pa.list_(pa.float32()))])
)

QUERY_DIR = "localize"  # OUT/localize/
QUERY_STEPS = ("detect", "describe", "query_planes", "retrieval", "match", "pose")  # timed per query
POSES = Table(
    "poses.parquet",
    schema=pa.schema([
        ("frame", pa.int64()), ("localized", pa.bool_()), ("reason", pa.string()),
        ("T_world_cam", pa.list_(pa.float64(), 16)), ("keypoints", pa.int32()), ("matches", pa.int32()),
        ("inliers", pa.int32()), ("planes", pa.int32()), ("retrieved", pa.list_(pa.int64())),
        ("time_s", pa.float64()), *((f"time_{s}_s", pa.float64()) for s in QUERY_STEPS),
    ]),
    required=("frame", "localized", "T_world_cam", "time_s", "time_match_s"),  # what eval localize reads
)  # fmt: skip
