"""What the places stage writes: places.parquet (one row per place) and floorplan.svg / floorplan.png (the
floor plan with every place's category), and the views table of `plan-views` (names and schemas:
pipelines/io/tables/places.py, docs/artifacts.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import shapely
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as MplPolygon

from pipelines.core.categorical import entropy
from pipelines.draw import Key, legend, place_labels, save
from pipelines.io.tables.places import PLACES, VIEWS_SCHEMA
from pipelines.places.geometry import Places


@dataclass(frozen=True)
class PlaceResult:
    """The categorization of one place: its distribution over `categories` and what drove it."""

    probs: np.ndarray
    objects: int
    drivers: list[str]


def write_places(folder: Path, places: Places, categories: list[str], results: list[PlaceResult]) -> None:
    rows = []
    for pid, name, poly, r in zip(places.ids, places.names, places.polygons, results, strict=True):
        evidence = r.objects > 0
        rows.append({
            "place": pid, "name": name, "polygon": poly.tolist(),
            "area_m2": float(shapely.Polygon(poly).area),
            "category": categories[int(np.argmax(r.probs))] if evidence else None,
            "probability": float(r.probs.max()), "categories": categories, "probs": r.probs.tolist(),
            "entropy": float(entropy(r.probs)),
            "objects": r.objects, "drivers": r.drivers,
        })  # fmt: skip
    PLACES.write(rows, folder)


def write_views(path: Path, t: np.ndarray, xy: np.ndarray, yaw: np.ndarray, pan: np.ndarray,
                place: list[int | None], gain: np.ndarray) -> None:  # fmt: skip
    cols = {
        "step": np.arange(len(t), dtype=np.int32), "t": t, "x": xy[:, 0], "y": xy[:, 1], "yaw": yaw,
        "pan": pan, "pan_deg": np.degrees(pan), "place": place, "gain": gain,
    }  # fmt: skip
    pq.write_table(pa.table(cols, schema=VIEWS_SCHEMA), path)


_PALETTE = ("#f6d6a8", "#cfe3f7", "#d9f2d0", "#f2d0e4", "#e0d7f5", "#fbe9b7", "#dddddd", "#c9eee9")
_UNKNOWN, _WALL, _OBJECT = "#ffffff", "#222222", "#c0392b"


def category_colour(categories: list[str], category: str | None) -> str:
    """A place's fill: its category's colour (fixed by the category's index), white when unknown."""
    return _UNKNOWN if category is None else _PALETTE[categories.index(category) % len(_PALETTE)]


def write_pictures(
    paths: list[Path],
    places: Places,
    categories: list[str],
    results: list[PlaceResult],
    walls: np.ndarray,
    objects_xy: np.ndarray,
    object_labels: list[str],
) -> None:
    """The floor plan as the places stage sees it (x right, y up): each place filled by its category and
    labelled with the category, its probability and the place id, walls (doors are gaps) and the mapped
    objects as labelled dots, with a legend; labels do not overlap. Written to every path (SVG, PNG)."""
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    top = [categories[int(np.argmax(r.probs))] if r.objects else None for r in results]
    for poly, cat in zip(places.polygons, top, strict=True):
        ax.add_patch(MplPolygon(poly, closed=True, fc=category_colour(categories, cat), ec="#888888", lw=1))
    for seg in walls:
        ax.plot(*np.asarray(seg).T, color=_WALL, lw=2.5, solid_capstyle="butt")
    if len(objects_xy):
        ax.plot(*np.asarray(objects_xy).T, ls="none", marker="o", ms=3, color=_OBJECT)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"places: {sum(c is not None for c in top)} of {len(top)} categorized")
    shown = [c for c in categories if c in top] + ([None] if None in top else [])
    keys = [
        Key(c or "no objects", "patch", {"fc": category_colour(categories, c), "ec": "#888888"})
        for c in shown
    ]
    keys += [Key("wall (doors are gaps)", "line", {"color": _WALL, "lw": 2.5}),
             Key("mapped object", "marker", {"marker": "o", "ms": 4, "color": _OBJECT})]  # fmt: skip
    legend(ax, keys, title="place category")
    anchors = [shapely.Polygon(p).representative_point().coords[0] for p in places.polygons]
    names = [
        f"{cat} {r.probs.max():.0%}\nplace {pid}" if cat else f"no objects\nplace {pid}"
        for pid, cat, r in zip(places.ids, top, results, strict=True)
    ]
    style = {"fontsize": 9, "fontweight": "bold", "color": "#222222"}
    rooms = place_labels(ax, anchors, names, keep_clear=objects_xy, **style)
    place_labels(ax, objects_xy, object_labels, fontsize=7, color=_OBJECT, avoid=rooms, keep_clear=objects_xy)
    save(fig, *paths)
