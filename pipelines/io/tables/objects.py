"""`semmap objects`' files in OUT/objects/ (docs/artifacts.md, section "objects"), shared by both
backends: objects.parquet, the instance map (one row per mapped object, removed ones included with
`status` = REMOVED, so a second session and the long-term evaluation can tell what was forgotten),
associations.parquet, the box meshes and the top view; and the voxels backend's own voxels.parquet,
uncertainty.ply and reobserve.parquet.

Boxes follow pipelines/core/boxes3d.py: `centre`, `size` (full extents along the box's x, y and world
z), `yaw` about world z, corners in its order.
"""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import FileName, Table

STAGE_DIR = "objects"  # OUT/objects/
ACTIVE, REMOVED = "active", "removed"

OBJECTS = Table(
    "objects.parquet",
    schema=pa.schema(
        [
            pa.field("instance", pa.int32(), nullable=False),  # map-wide id, stable across sessions
            pa.field("label", pa.string(), nullable=False),  # argmax of probs (a label or `other`)
            pa.field("label_index", pa.int32(), nullable=False),  # 0…K−1, K = `other`
            pa.field("probs", pa.list_(pa.float32()), nullable=False),  # K+1 fused class probabilities
            pa.field("entropy", pa.float32(), nullable=False),  # of probs, nats
            pa.field("score", pa.float32(), nullable=False),  # existence confidence in [0, 1]
            pa.field("centre", pa.list_(pa.float64(), 3), nullable=False),  # world, m
            pa.field("size", pa.list_(pa.float64(), 3), nullable=False),  # m
            pa.field("yaw", pa.float64(), nullable=False),  # rad
            pa.field("corners_observed", pa.list_(pa.bool_(), 8), nullable=False),  # ever seen, per corner
            pa.field("observations", pa.int32(), nullable=False),  # detections fused
            pa.field("views", pa.int32(), nullable=False),  # frames detected in or expected in
            pa.field("first_seen", pa.int32(), nullable=False),  # frame
            pa.field("last_seen", pa.int32(), nullable=False),  # frame
            pa.field("session", pa.int32(), nullable=False),  # last session that saw or updated it
            pa.field("status", pa.string(), nullable=False),  # ACTIVE or REMOVED
        ]
    ),
)
# The voxels backend appends these float32 / int32 / bool columns to objects.parquet, in this order.
VOXEL_OBJECT_COLUMNS = pa.schema([
    ("semantic_uncertainty", pa.float32()), ("semantic_vacuity", pa.float32()),
    ("expected_entropy", pa.float32()), ("geometric_uncertainty", pa.float32()),
    ("instance_ambiguity", pa.float32()), ("voxels", pa.int32()), ("reobserve", pa.bool_()),
    ("reclassify", pa.bool_()),
])  # fmt: skip
ASSOCIATIONS = Table(
    "associations.parquet",
    schema=pa.schema([
        pa.field("frame", pa.int32(), nullable=False), pa.field("det", pa.int32(), nullable=False),
        pa.field("instance", pa.int32(), nullable=False), pa.field("session", pa.int32(), nullable=False),
    ]),
)  # fmt: skip
PLY, GLB, PNG = FileName("objects.ply"), FileName("objects.glb"), FileName("objects.png")

VOXEL_SIZE_KEY = b"voxel_size_m"  # voxels.parquet schema metadata: the edge of its voxels, m
VOXELS = Table(
    "voxels.parquet",
    schema=pa.schema([
        ("key", pa.list_(pa.int32(), 3)), ("instance", pa.int32()), ("instance_evidence", pa.float32()),
        ("background_evidence", pa.float32()), ("total_evidence", pa.float32()),
        ("occupancy", pa.float32()), ("hits", pa.int32()), ("misses", pa.int32()),
        ("vacuity", pa.float32()), ("ambiguity", pa.float32()),
    ]),
)  # fmt: skip
UNCERTAINTY_PLY = FileName("uncertainty.ply")
REOBSERVE = Table(
    "reobserve.parquet",
    schema=pa.schema([
        ("instance", pa.int32()), ("label", pa.string()), ("reobserve", pa.bool_()),
        ("reclassify", pa.bool_()), ("geometric_uncertainty", pa.float32()),
        ("semantic_uncertainty", pa.float32()), ("candidates", pa.list_(pa.string())),
        ("best_frames", pa.list_(pa.int32())),
    ]),
)  # fmt: skip
