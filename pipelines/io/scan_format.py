"""The `semmap-scan/1` scan-folder format: names, the frames table schema and scan.json's metadata.

See docs/scan-format.md for the full description.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from pipelines.core.camera import PinholeCamera
from pipelines.errors import BadInputError

FORMAT = "semmap-scan/1"
SCAN_JSON = "scan.json"
FRAMES_PARQUET = "frames.parquet"
DETECTIONS_PARQUET = "detections.parquet"
GT_DIR = "gt"

# A pose's rotation may deviate from orthonormal by at most this (max |R^T R - I|) in a scan folder.
# Importers project onto SO(3) first, so stored poses are orthonormal to ~1e-15.
POSE_RIGID_TOL = 1e-6

FRAMES_SCHEMA = pa.schema(
    [
        pa.field("frame", pa.int32(), nullable=False),
        pa.field("timestamp", pa.float64(), nullable=False),
        pa.field("rgb", pa.string(), nullable=False),
        pa.field("depth", pa.string(), nullable=True),
        pa.field("T_world_cam", pa.list_(pa.float64(), 16), nullable=False),
        pa.field("pose_cov", pa.list_(pa.float64(), 36), nullable=True),
    ]
)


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

    def to_json(self) -> dict[str, Any]:
        return {
            "format": self.format,
            "name": self.name,
            "camera": self.camera.to_dict(),
            "source": self.source,
            "labels": self.labels,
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
        keys = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale")
        if not isinstance(cam, dict) or any(k not in cam for k in keys):
            raise BadInputError(path, f"camera must have the keys {', '.join(keys)}")
        try:
            camera = PinholeCamera(
                int(cam["width"]), int(cam["height"]), float(cam["fx"]), float(cam["fy"]),
                float(cam["cx"]), float(cam["cy"]), float(cam["depth_scale"]),
            )
        except (TypeError, ValueError):
            raise BadInputError(path, "camera values must be numbers") from None
        problem = camera_problem(camera)
        if problem is not None:
            raise BadInputError(path, problem)
        labels = data.get("labels", [])
        if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
            raise BadInputError(path, "labels must be a list of strings")
        return cls(
            name=str(data.get("name", path.parent.name)),
            camera=camera,
            source=dict(data.get("source") or {}),
            labels=labels,
            format=fmt,
        )

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")
