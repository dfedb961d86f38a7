"""`semmap floorplan`'s files in OUT/floorplan/ (docs/artifacts.md, section "floorplan"): the walls,
openings and rooms tables, the thick-wall mesh and the SVG/PNG top views, and the readers the stages
that build on a floor plan share (places, the objects' top view, localize's wall planes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from pipelines.io.tables import FileName, Table

STAGE_DIR = "floorplan"  # OUT/floorplan/

WALLS = Table(
    "walls.parquet",
    schema=pa.schema([
        ("wall", pa.int32()), ("pps", pa.list_(pa.float64(), 3)), ("pps_cov", pa.list_(pa.float64(), 9)),
        ("normal", pa.list_(pa.float64(), 3)), ("start", pa.list_(pa.float64(), 2)),
        ("end", pa.list_(pa.float64(), 2)), ("z_min", pa.float64()), ("z_max", pa.float64()),
        ("thickness_m", pa.float64()), ("thickness_std_m", pa.float64()),
        ("thickness_observed", pa.bool_()), ("observations", pa.int32()),
    ]),
)  # fmt: skip
OPENINGS = Table(
    "openings.parquet",
    schema=pa.schema([
        ("opening", pa.int32()), ("wall", pa.int32()), ("kind", pa.string()),
        ("start", pa.list_(pa.float64(), 2)), ("end", pa.list_(pa.float64(), 2)),
        ("z_min", pa.float64()), ("z_max", pa.float64()), ("width_m", pa.float64()), ("votes", pa.int32()),
    ]),
)  # fmt: skip
ROOMS = Table(
    "rooms.parquet",
    schema=pa.schema([
        ("room", pa.int32()), ("polygon", pa.list_(pa.list_(pa.float64(), 2))), ("area_m2", pa.float64()),
        ("category", pa.string()),
    ]),
)  # fmt: skip
MESH, SVG, PNG = FileName("floorplan.ply"), FileName("floorplan.svg"), FileName("floorplan.png")
DOOR = "door"  # OPENINGS `kind` of a door (the other kind is "window")


def wall_segments(folder: Path) -> list[tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]]:
    """Each wall of the floor plan in `folder` as (start (2,), end (2,), door gaps), a gap being the
    distances along the wall (from start) where a door cuts it; BadInputError names a bad table."""
    walls = WALLS.read(folder, ["wall", "start", "end"]).to_pylist()
    doors: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for o in OPENINGS.read(folder, ["wall", "kind", "start", "end"]).to_pylist():
        if o["kind"] == DOOR:
            doors.setdefault(int(o["wall"]), []).append((np.asarray(o["start"]), np.asarray(o["end"])))
    out = []
    for w in walls:
        a, b = np.asarray(w["start"], np.float64), np.asarray(w["end"], np.float64)
        u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
        gaps = [tuple(sorted(((s - a) @ u, (e - a) @ u))) for s, e in doors.get(w["wall"], [])]
        out.append((a, b, gaps))
    return out
