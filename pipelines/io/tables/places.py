"""`semmap places`' files in OUT/places/ (docs/artifacts.md, section "places"): places.parquet (one row
per place), the floor plan drawn with every place's category, and the views table of `plan-views`."""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import FileName, Table

STAGE_DIR = "places"  # OUT/places/

PLACES = Table(
    "places.parquet",
    schema=pa.schema([
        pa.field("place", pa.int32(), nullable=False),
        pa.field("name", pa.string(), nullable=True),
        pa.field("polygon", pa.list_(pa.list_(pa.float64(), 2)), nullable=False),
        pa.field("area_m2", pa.float64(), nullable=False),
        pa.field("category", pa.string(), nullable=True),
        pa.field("probability", pa.float64(), nullable=False),
        pa.field("categories", pa.list_(pa.string()), nullable=False),
        pa.field("probs", pa.list_(pa.float64()), nullable=False),
        pa.field("entropy", pa.float64(), nullable=False),
        pa.field("objects", pa.int32(), nullable=False),
        pa.field("drivers", pa.list_(pa.string()), nullable=False),
    ]),
)  # fmt: skip
SVG, PNG = FileName("floorplan.svg"), FileName("floorplan.png")


VIEWS_SCHEMA = pa.schema([
    pa.field("step", pa.int32(), nullable=False),
    pa.field("t", pa.float64(), nullable=False),
    pa.field("x", pa.float64(), nullable=False),
    pa.field("y", pa.float64(), nullable=False),
    pa.field("yaw", pa.float64(), nullable=False),
    pa.field("pan", pa.float64(), nullable=False),
    pa.field("pan_deg", pa.float64(), nullable=False),
    pa.field("place", pa.int32(), nullable=True),
    pa.field("gain", pa.float64(), nullable=False),
])  # fmt: skip


def views(policy: str) -> Table:
    """`plan-views`' table of a pan policy (default file name of `semmap places plan-views`)."""
    return Table(f"views_{policy}.parquet", schema=VIEWS_SCHEMA)
