"""The `semmap-scan/1` scan-folder format: names, the frames table schema and scan.json's metadata.

See docs/scan-format.md for the full description.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError
from pipelines.io.tables import ColumnTypes, column_type_problem
from pipelines.io.tables.scan import DETECTIONS, DETECTIONS_COLUMN_TYPES, FORMAT, FRAMES, GT_DIR
from pipelines.io.tables.scan import SCAN_JSON as _SCAN_JSON

# The names of the scan format's files and their schemas are declared in io/tables/scan.py; these are
# the short names the scan reader, writer and validator use.
SCAN_JSON = _SCAN_JSON.name
FRAMES_PARQUET, FRAMES_SCHEMA, FRAMES_COLUMN_TYPES = FRAMES.name, FRAMES.schema, FRAMES.column_types
DETECTIONS_PARQUET, DETECTIONS_SCHEMA = DETECTIONS.name, DETECTIONS.schema
__all__ = [
    "DETECTIONS_COLUMN_TYPES",
    "DETECTIONS_PARQUET",
    "DETECTIONS_SCHEMA",
    "FORMAT",
    "FRAMES_COLUMN_TYPES",
    "FRAMES_PARQUET",
    "FRAMES_SCHEMA",
    "GT_DIR",
    "SCAN_JSON",
    "ColumnTypes",
    "ScanMeta",
    "camera_problem",
    "check_stored_paths",
    "column_type_problem",
]

# A pose's rotation may deviate from orthonormal by at most this (max |R^T R - I|) in a scan folder.
# Importers project onto SO(3) first, so stored poses are orthonormal to ~1e-15.
POSE_RIGID_TOL = 1e-6


# A path stored in a table (frames.parquet rgb/depth, detections.parquet mask) names a file inside the
# table's folder: relative (no leading / or \\, no drive letter) and without a `..` component. What it
# names may be a symlink to anywhere (`semmap import --link` makes them): the folder's owner made the
# link, whereas a table's strings may come from any converter, so only they are checked.
_ABSOLUTE = r"^([/\\]|[A-Za-z]:)"
_PARENT = r"(^|[/\\])\.\.([/\\]|$)"


def _first_outside(paths: pa.ChunkedArray) -> int | None:
    """The first row whose stored path is absolute or climbs out with `..` (nulls are fine), or None."""
    if len(paths) == 0 or pa.types.is_null(paths.type):
        return None
    bad = pc.or_kleene(pc.match_substring_regex(paths, _ABSOLUTE), pc.match_substring_regex(paths, _PARENT))
    hits = pc.indices_nonzero(pc.fill_null(bad, False))
    return int(hits[0].as_py()) if len(hits) else None


def check_stored_paths(path: Path, table: pa.Table, columns: Sequence[str]) -> None:
    """BadInputError naming the table `path`, the row and its frame, at the first path stored in
    `columns` that leaves the table's folder (vectorized: one regex pass per column)."""
    for column in columns:
        row = _first_outside(table.column(column))
        if row is not None:
            stored, frame = table.column(column)[row].as_py(), table.column("frame")[row].as_py()
            raise BadInputError(
                path,
                f"row {row} (frame {frame}): {column} path {stored!r} leaves the scan folder"
                " (stored paths are relative, without '..')",
            )


_CAMERA_INTS = ("width", "height")
_CAMERA_FLOATS = ("fx", "fy", "cx", "cy", "depth_scale")


def _camera_from_json(cam: dict[str, Any], path: Path) -> PinholeCamera:
    """The camera of scan.json's `camera` object; BadInputError unless every value is a JSON number (a
    string such as "525" would be converted by one reader and refused by another) and the size integral."""
    for k in (*_CAMERA_INTS, *_CAMERA_FLOATS):
        v = cam[k]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise BadInputError(path, f"camera {k} must be a number, got {v!r} ({type(v).__name__})")
    for k in _CAMERA_INTS:
        if not float(cam[k]).is_integer():
            raise BadInputError(path, f"camera {k} must be an integer, got {cam[k]!r}")
    return PinholeCamera(*(int(cam[k]) for k in _CAMERA_INTS), *(float(cam[k]) for k in _CAMERA_FLOATS))


def camera_problem(camera: PinholeCamera) -> str | None:
    """Why a camera cannot describe a scan's images, or None when it can."""
    if camera.width <= 0 or camera.height <= 0:
        return f"camera size must be positive, got {camera.width}×{camera.height}"
    if not (camera.fx > 0 and camera.fy > 0):
        return f"focal length must be positive, got fx={camera.fx}, fy={camera.fy}"
    if not camera.depth_scale > 0:
        return f"depth_scale must be positive, got {camera.depth_scale}"
    if not all(math.isfinite(v) for v in (camera.fx, camera.fy, camera.cx, camera.cy, camera.depth_scale)):
        return "camera values must be finite"
    return None


@dataclass
class ScanMeta:
    """Contents of scan.json."""

    name: str
    camera: PinholeCamera
    source: dict[str, Any] = field(default_factory=dict)
    labels: list[str] = field(default_factory=list)
    format: str = FORMAT
    # how detections.parquet was made, by `semmap detect` (docs/detect.md); empty when not recorded
    detections: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": self.format,
            "name": self.name,
            "camera": self.camera.to_dict(),
            "source": self.source,
            "labels": self.labels,
            **({"detections": self.detections} if self.detections else {}),
        }

    @classmethod
    def load(cls, path: Path) -> ScanMeta:
        """Parse and check scan.json; every problem is a BadInputError naming the file."""
        if not path.is_file():
            raise BadInputError(path, "missing (not a semmap scan folder)")
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInputError(path, f"unreadable JSON ({exc})") from None
        if not isinstance(data, dict):
            raise BadInputError(path, "must hold a JSON object")
        fmt = data.get("format")
        if fmt != FORMAT:
            raise BadInputError(path, f"unknown format version {fmt!r} (this semmap reads {FORMAT!r})")
        cam = data.get("camera")
        keys = (*_CAMERA_INTS, *_CAMERA_FLOATS)
        if not isinstance(cam, dict) or any(k not in cam for k in keys):
            raise BadInputError(path, f"camera must have the keys {', '.join(keys)}")
        camera = _camera_from_json(cam, path)
        problem = camera_problem(camera)
        if problem is not None:
            raise BadInputError(path, problem)
        labels = data.get("labels", [])
        if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
            raise BadInputError(path, "labels must be a list of strings")
        if len(set(labels)) != len(labels):
            raise BadInputError(path, "labels must be unique (probability vectors index them)")
        if not isinstance(data.get("name", ""), str):
            raise BadInputError(path, f"name must be a string, got {data['name']!r}")
        for key in ("source", "detections"):
            if not isinstance(data.get(key) or {}, dict):
                raise BadInputError(path, f"{key} must be a JSON object")
        return cls(
            name=data.get("name", path.parent.name),
            camera=camera,
            source=dict(data.get("source") or {}),
            labels=labels,
            format=fmt,
            detections=dict(data.get("detections") or {}),
        )

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")
