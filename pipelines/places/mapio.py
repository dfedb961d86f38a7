"""Reading what the places stage builds on: place polygons (a file, or the floor plan's rooms), the
floor plan's walls and doors, and the mapped objects with their label set (docs/artifacts.md)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from pipelines.core.geometry2d import subtract_intervals
from pipelines.errors import BadInputError
from pipelines.io.artifacts import MANIFEST
from pipelines.io.tables import floorplan, objects
from pipelines.io.tables.scan import SCAN_JSON
from pipelines.places.geometry import Places

WHOLE_MAP_MARGIN_M = 0.5


@dataclass(frozen=True)
class MappedObjects:
    """Active mapped objects: class distributions (N, K+1) over `labels` + other, scores, centres (N, 3).

    When the scan's label set cannot be found, `labels` are the objects' own argmax labels and each
    distribution keeps its top mass on the label and the rest on `other`."""

    instance: np.ndarray
    label: list[str]
    probs: np.ndarray
    score: np.ndarray
    centre: np.ndarray
    labels: list[str]


def read_places_file(path: Path) -> Places:
    """Place polygons from a JSON file {"places": [{"id", "polygon": [[x, y], …], "name"?}]} (the format of
    gt/places.json; its `category` is ignored — it is what is being estimated)."""
    try:
        data = json.loads(Path(path).read_text())
        items = data["places"]
        ids = tuple(int(p["id"]) for p in items)
        polys = tuple(np.asarray(p["polygon"], np.float64) for p in items)
        names = tuple(p.get("name") for p in items)
    except FileNotFoundError:
        raise BadInputError(path, "missing") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(path, f"not a places file ({type(exc).__name__}: {exc})") from None
    for pid, poly in zip(ids, polys, strict=True):
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.all(np.isfinite(poly)):
            raise BadInputError(path, f"place {pid}: polygon must be ≥ 3 finite [x, y] points")
        if not shapely.Polygon(poly).is_valid or shapely.Polygon(poly).area <= 0:
            raise BadInputError(path, f"place {pid}: polygon is not a simple polygon with an area")
    if not ids:
        raise BadInputError(path, "no places")
    if len(set(ids)) != len(ids):
        raise BadInputError(path, "place ids must be unique")
    return Places(ids, polys, names)


def finished(plan_dir: Path | None) -> Path | None:
    """`plan_dir` when it holds a finished floor plan (its manifest), else None."""
    return plan_dir if plan_dir is not None and (plan_dir / MANIFEST).is_file() else None


def floorplan_dir(map_dir: Path) -> Path | None:
    """MAP/floorplan when it holds a finished floor plan, else None."""
    return finished(Path(map_dir) / floorplan.STAGE_DIR)


def objects_dir(map_dir: Path) -> Path:
    """The objects folder of MAP: MAP/objects, or MAP itself when it holds objects.parquet."""
    root = Path(map_dir)
    return root if objects.OBJECTS.path(root).is_file() else root / objects.STAGE_DIR


def read_rooms(plan_dir: Path | None) -> Places | None:
    """The floor plan's rooms as places, None without a floor plan (or one that found no room)."""
    plan_dir = finished(plan_dir)
    if plan_dir is None:
        return None
    t = floorplan.ROOMS.read(plan_dir, ["room", "polygon"])
    if t.num_rows == 0:
        return None
    polys = tuple(np.asarray(p, np.float64).reshape(-1, 2) for p in t["polygon"].to_pylist())
    return Places(tuple(int(r) for r in t["room"].to_pylist()), polys, (None,) * t.num_rows)


def whole_map(objects: MappedObjects) -> Places:
    """One place around every mapped object (the map has no rooms): their hull grown by a margin."""
    hull = shapely.MultiPoint(objects.centre[:, :2]).convex_hull.buffer(WHOLE_MAP_MARGIN_M)
    return Places((1,), (np.asarray(hull.exterior.coords)[:-1],), ("map",))


def read_walls(plan_dir: Path | None) -> np.ndarray:
    """(S, 2, 2) wall centreline pieces of the floor plan with its doors cut out ((0, 2, 2) without one)."""
    plan_dir = finished(plan_dir)
    if plan_dir is None:
        return np.zeros((0, 2, 2))
    pieces = [subtract_intervals(a, b, gaps) for a, b, gaps in floorplan.wall_segments(plan_dir)]
    return np.concatenate(pieces) if pieces else np.zeros((0, 2, 2))


def _labels_of(folder: Path) -> list[str] | None:
    """The label set of the scan the objects were mapped from (via the stage's manifest inputs)."""
    try:
        inputs = json.loads((folder / MANIFEST).read_text()).get("inputs", [])
    except (OSError, json.JSONDecodeError):
        return None
    for root in inputs:
        try:
            return list(json.loads(SCAN_JSON.path(root).read_text())["labels"])
        except (OSError, json.JSONDecodeError, KeyError, TypeError):
            continue
    return None


def read_objects(folder: Path) -> MappedObjects:
    """Active objects of an objects folder's objects.parquet."""
    path = objects.OBJECTS.path(folder)
    columns = ["instance", "label", "probs", "score", "centre", "status"]
    t = objects.OBJECTS.read(path, columns)
    rows = [r for r in t.to_pylist() if r["status"] == objects.ACTIVE]
    labels = _labels_of(folder)
    n = len(rows)
    centre = np.array([r["centre"] for r in rows], np.float64).reshape(n, 3)
    score = np.array([r["score"] for r in rows], np.float64)
    if not (np.all(np.isfinite(centre)) and np.all((score >= 0) & (score <= 1))):
        raise BadInputError(path, "centres must be finite and scores within [0, 1]")
    if labels is not None and all(len(r["probs"]) == len(labels) + 1 for r in rows):
        probs = np.array([r["probs"] for r in rows], np.float64).reshape(n, len(labels) + 1)
    else:  # unknown label set: keep each object's argmax mass on its label, the rest on `other`
        labels = sorted({r["label"] for r in rows if r["label"] != "other"})
        probs = np.zeros((n, len(labels) + 1))
        for i, r in enumerate(rows):
            top = float(max(r["probs"])) if r["probs"] else 1.0
            probs[i, labels.index(r["label"]) if r["label"] in labels else len(labels)] += top
            probs[i, len(labels)] += 1.0 - top
    if not np.all(np.isfinite(probs)) or np.any(probs < 0):
        raise BadInputError(path, "probs must be finite and non-negative")
    return MappedObjects(
        np.array([r["instance"] for r in rows], np.int64),
        [r["label"] for r in rows],
        probs,
        score,
        centre,
        labels,
    )
