"""The ground truth in a scan's gt/ folder (docs/ground-truth.md), written by `semmap synth` and read by
the evaluations (and by the places simulator, which drives a robot through the true layout). Names are
relative to the scan folder.

floorplan.json (walls, openings, rooms: the layout format without objects), layout.json (the whole
layout: `semmap synth --layout gt/layout.json` renders the scene again), objects.parquet, places.json,
instances.ply (surface samples with per-vertex `instance` and `stuff` ids), trajectory.parquet (the
exact poses), visibility.json (how much of each element the scan saw), changes.json (a second session's
object changes), detections_truth.parquet and object_visibility.parquet (the simulated detector's
truth: what each detection is, and every visible object's true box per frame)."""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import FileName, JsonDoc, Table
from pipelines.io.tables.scan import GT_DIR

FLOORPLAN_JSON = JsonDoc(f"{GT_DIR}/floorplan.json")
LAYOUT_JSON = JsonDoc(f"{GT_DIR}/layout.json")
PLACES_JSON = JsonDoc(f"{GT_DIR}/places.json")
VISIBILITY_JSON = JsonDoc(f"{GT_DIR}/visibility.json")
CHANGES_JSON = JsonDoc(f"{GT_DIR}/changes.json")
INSTANCES_PLY = FileName(f"{GT_DIR}/instances.ply")
# opening kinds of floorplan.json / layout.json one walks through (a window is not); the doors class of
# `semmap eval floorplan` holds them all: a door-less passage looks like an open door without a leaf
PASSABLE_KINDS = ("door", "passage")

OBJECTS = Table(
    f"{GT_DIR}/objects.parquet",
    schema=pa.schema([
        pa.field("instance", pa.int32(), nullable=False),
        pa.field("label", pa.string(), nullable=False),
        pa.field("in_label_set", pa.bool_(), nullable=False),
        pa.field("centre", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("size", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("yaw", pa.float64(), nullable=False),
        pa.field("room", pa.int32(), nullable=False),
        pa.field("room_category", pa.string(), nullable=True),
        pa.field("shape", pa.string(), nullable=False),
        pa.field("distractor", pa.bool_(), nullable=False),
        pa.field("session", pa.int32(), nullable=False),
    ]),
)  # fmt: skip
TRAJECTORY = Table(
    f"{GT_DIR}/trajectory.parquet",
    schema=pa.schema([
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("timestamp", pa.float64(), nullable=False),
        pa.field("T_world_cam", pa.list_(pa.float64(), 16), nullable=False),
    ]),
)  # fmt: skip
DETECTIONS_TRUTH = Table(
    f"{GT_DIR}/detections_truth.parquet",
    schema=pa.schema([
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("det", pa.int32(), nullable=False),
        pa.field("instance", pa.int32(), nullable=False),
        pa.field("true_label", pa.string(), nullable=True),
        pa.field("mask_iou", pa.float32(), nullable=True),
    ]),
)  # fmt: skip
OBJECT_VISIBILITY = Table(
    f"{GT_DIR}/object_visibility.parquet",
    schema=pa.schema([
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("instance", pa.int32(), nullable=False),
        pa.field("visible_area", pa.int32(), nullable=False),
        pa.field("visible_fraction", pa.float32(), nullable=False),
        pa.field("p_detect", pa.float32(), nullable=False),
        pa.field("det", pa.int32(), nullable=False),  # −1: missed
        pa.field("box", pa.list_(pa.float32(), 4), nullable=False),
    ]),
)  # fmt: skip
