"""Reading and checking the object-map evaluation's inputs: PRED's objects.parquet (and voxels.parquet
of a voxel map) and GT's objects, visibility, surface samples and changes; a BadInputError names the
file and the problem."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d
import pyarrow as pa

from eval.objects.model import OTHER, MapObjects, Truth, TruthObjects
from pipelines.errors import BadInputError
from pipelines.io.parquet import read_table
from pipelines.io.scan_reader import Scan
from pipelines.io.tables import gt as gt_files
from pipelines.io.tables import objects as map_files
from pipelines.io.tables.objects import ACTIVE, REMOVED, VOXEL_SIZE_KEY

STAGE_DIR = map_files.STAGE_DIR  # `semmap objects SCAN OUT` writes OUT/objects/
OBJECTS_PARQUET = map_files.OBJECTS.name
GT_OBJECTS, GT_INSTANCES = gt_files.OBJECTS.name, gt_files.INSTANCES_PLY.name
GT_VISIBILITY, GT_CHANGES = gt_files.VISIBILITY_JSON.name, gt_files.CHANGES_JSON.name
VOXELS_PARQUET = map_files.VOXELS.name  # a voxel map's voxels, next to its objects.parquet
VGA_AREA = 640.0 * 480.0
GT_FILES = (GT_OBJECTS, GT_INSTANCES, GT_VISIBILITY, GT_CHANGES)  # what GT may hold for this evaluation


def find_objects_table(pred: Path) -> Path:
    """PRED's objects.parquet: PRED/objects.parquet or PRED/objects/objects.parquet."""
    pred = Path(pred)
    for folder in (pred, pred / STAGE_DIR):
        if (folder / OBJECTS_PARQUET).is_file():
            return folder / OBJECTS_PARQUET
    raise BadInputError(
        pred, f"no {OBJECTS_PARQUET} here or in {STAGE_DIR}/ (expected a `semmap objects` output folder)"
    )


def _read_table(path: Path, columns: list[str], what: str) -> pa.Table:
    return read_table(path, columns, missing=f"missing ({what})", unreadable="unreadable")


_KINDS = {  # numpy dtype of a column: the Arrow value types it accepts, and their name in messages
    np.int64: (pa.types.is_integer, "integers"),
    float: (lambda t: pa.types.is_floating(t) or pa.types.is_integer(t), "numbers"),
    bool: (pa.types.is_boolean, "booleans"),
    str: (lambda t: pa.types.is_string(t) or pa.types.is_large_string(t), "strings"),
}


def _column(table: pa.Table, name: str, path: Path, dtype: type, width: int | None = None) -> np.ndarray:
    """A column as a numpy array of `dtype` (width: a list of that many values per row), or a
    BadInputError naming the column."""
    accepts, kind = _KINDS[dtype]
    arrow_type = table.schema.field(name).type
    is_list = pa.types.is_list(arrow_type) or pa.types.is_fixed_size_list(arrow_type)
    if is_list:
        arrow_type = arrow_type.value_type
    values = table.column(name).to_pylist()
    try:
        if is_list != (width is not None) or not accepts(arrow_type) or any(v is None for v in values):
            raise ValueError
        arr = np.array(values, dtype=dtype)
        if width is not None and arr.shape != (len(values), width):
            raise ValueError
    except (ValueError, TypeError):
        each = f" ({width} per row)" if width else ""
        raise BadInputError(path, f"column {name} must hold {kind}{each}, without nulls") from None
    if dtype is float and not np.isfinite(arr).all():
        raise BadInputError(path, f"column {name} has NaN or infinite values")
    return arr.reshape(len(values), width) if width else arr


def _boxes(table: pa.Table, path: Path) -> dict[str, np.ndarray]:
    """instance, label, centre, size, yaw of a table of boxes, checked."""
    cols = {
        "instance": _column(table, "instance", path, np.int64),
        "label": _column(table, "label", path, str).astype(object),
        "centre": _column(table, "centre", path, float, 3),
        "size": _column(table, "size", path, float, 3),
        "yaw": _column(table, "yaw", path, float),
    }
    if len(np.unique(cols["instance"])) != len(cols["instance"]):
        raise BadInputError(path, "duplicate instance ids")
    if (cols["size"] < 0).any():
        raise BadInputError(path, "box sizes must not be negative")
    return cols


def load_map(path: Path, labels: list[str]) -> MapObjects:
    """Every row of an objects.parquet (schema: pipelines/io/tables/objects.py)."""
    table = _read_table(path, ["instance", "label", "score", "centre", "size", "yaw", "status"], "PRED")
    cols = _boxes(table, path)
    status = _column(table, "status", path, str)
    bad = sorted(set(status.tolist()) - {ACTIVE, REMOVED})
    if bad:
        raise BadInputError(path, f"status must be {ACTIVE} or {REMOVED}, got {bad[0]!r}")
    unknown = sorted(set(cols["label"].tolist()) - {*labels, OTHER})
    if unknown:
        raise BadInputError(path, f"label {unknown[0]!r} is neither in GT's label set nor {OTHER!r}")
    return MapObjects(**cols, score=_column(table, "score", path, float), active=status == ACTIVE)


def load_voxels(path: Path) -> tuple[np.ndarray, np.ndarray, float] | None:
    """keys, instance and voxel size of a voxel map's voxels.parquet (None when PRED has none)."""
    if not path.is_file():
        return None
    table = _read_table(path, ["key", "instance"], "PRED's voxels")
    size = (table.schema.metadata or {}).get(VOXEL_SIZE_KEY)
    try:
        edge = float(size)
    except (TypeError, ValueError):
        raise BadInputError(
            path, f"schema metadata {VOXEL_SIZE_KEY.decode()} missing or not a number"
        ) from None
    if not edge > 0:
        raise BadInputError(path, f"{VOXEL_SIZE_KEY.decode()} must be positive, got {edge}")
    return _column(table, "key", path, np.int64, 3), _column(table, "instance", path, np.int64), edge


def _visible_px(root: Path, instance: np.ndarray, scale: float) -> np.ndarray | None:
    """Pixels each object was seen in over the scan, at 640×480 (None without gt/visibility.json)."""
    path = root / GT_VISIBILITY
    if not path.is_file():
        return None
    try:
        seen = json.loads(path.read_text())["objects"]
        px = np.array([float(seen.get(str(int(i)), 0)) for i in instance])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise BadInputError(path, f"not a visibility file with object pixel counts ({exc})") from None
    return px * scale


def _samples(root: Path) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Surface samples of gt/instances.ply and their instance ids (None, None without the file)."""
    path = root / GT_INSTANCES
    if not path.is_file():
        return None, None
    try:
        with path.open("rb") as f:
            magic = f.read(4)
    except OSError as exc:
        raise BadInputError(path, f"unreadable ({exc.strerror})") from None
    cloud = None
    if magic == b"ply\n":  # Open3D's reader prints to the terminal on a foreign file: check first
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            cloud = o3d.t.io.read_point_cloud(str(path))
    if cloud is None or "positions" not in cloud.point or "instance" not in cloud.point:
        raise BadInputError(path, "unreadable, or its vertices have no `instance` property")
    points = cloud.point["positions"].numpy().astype(float)
    return points, cloud.point["instance"].numpy().reshape(-1).astype(np.int64)


def _changes(root: Path) -> list[dict] | None:
    path = root / GT_CHANGES
    if not path.is_file():
        return None
    try:
        changes = json.loads(path.read_text())
        for ch in changes:
            int(ch["instance"])
            if ch["change"] in ("moved", "removed") and len(ch["old_centre"]) != 3:
                raise ValueError("old_centre must have 3 values")
            float(ch.get("old_place_seen_px", 0))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(path, f"not a list of object changes ({type(exc).__name__}: {exc})") from None
    return changes


def load_truth(gt_scan: Path, config: dict[str, Any]) -> Truth:
    """GT's objects (which count), surface samples and changes."""
    scan = Scan.open(gt_scan)
    path = scan.root / GT_OBJECTS
    table = _read_table(path, ["instance", "label", "in_label_set", "centre", "size", "yaw"], "GT needs it")
    cols = _boxes(table, path)
    in_set = _column(table, "in_label_set", path, bool) & np.isin(cols["label"], scan.meta.labels)
    scale = VGA_AREA / (scan.camera.width * scan.camera.height)
    visible = _visible_px(scan.root, cols["instance"], scale)
    counted = in_set if visible is None else in_set & (visible >= config["min_visible_px"])
    points, point_instance = _samples(scan.root)
    return Truth(
        root=scan.root,
        labels=list(scan.meta.labels),
        objects=TruthObjects(**cols, in_set=in_set, counted=counted),
        points=points,
        point_instance=point_instance,
        changes=_changes(scan.root),
        visibility_known=visible is not None,
        vga_scale=scale,
    )
