"""The object map's files, shared by every backend: objects.parquet, associations.parquet
(which detection was fused into which object), objects.ply / objects.glb (active boxes as meshes
coloured by class) and objects.png (top view, over the floor plan's walls when OUT/floorplan exists).
Names and schemas: pipelines/io/tables/objects.py (docs/artifacts.md, section "objects")."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import matplotlib
import numpy as np
import pyarrow as pa
import trimesh
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as MplPolygon

from pipelines.core.boxes3d import box_corners
from pipelines.draw import Key, legend, place_labels, save
from pipelines.io.tables import floorplan
from pipelines.io.tables.objects import ASSOCIATIONS, GLB, OBJECTS, PLY, PNG
from pipelines.objects.model import MapObject, entry_names, write_objects

# Triangles of a box over its corners (pipelines/core/boxes3d.py order), outward.
_BOX_FACES = np.array([
    [0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
    [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7],
])  # fmt: skip


def class_colour(label_index: int) -> np.ndarray:
    """RGB in [0, 1] of a class, stable across maps (matplotlib's tab20 by label index)."""
    return np.asarray(matplotlib.colormaps["tab20"](label_index % 20)[:3])


def empty_glb() -> bytes:
    """A valid binary glTF 2.0 file with one empty scene (header and a space-padded JSON chunk)."""
    body = json.dumps({"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0}).encode()
    body += b" " * (-len(body) % 4)
    chunk = struct.pack("<II", len(body), 0x4E4F534A) + body  # chunk type "JSON"
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunk)) + chunk


def box_mesh(objects: list[MapObject]) -> trimesh.Trimesh:
    """The boxes of `objects` as one triangle mesh with per-vertex class colours."""
    if not objects:
        return trimesh.Trimesh()
    verts = np.concatenate([box_corners(*o.box) for o in objects])
    faces = np.concatenate([_BOX_FACES + 8 * k for k in range(len(objects))])
    colours = np.repeat([class_colour(o.label_index) for o in objects], 8, axis=0)
    rgba = np.hstack([colours, np.ones((len(colours), 1))])
    return trimesh.Trimesh(verts, faces, vertex_colors=(255 * rgba).astype(np.uint8), process=False)


def associations_table(links: list[tuple[int, int, int]], session: int) -> pa.Table:
    a = np.asarray(links, dtype=np.int32).reshape(-1, 3)
    cols = [a[:, 0], a[:, 1], a[:, 2], np.full(len(a), session, np.int32)]
    return pa.Table.from_arrays([pa.array(c, pa.int32()) for c in cols], schema=ASSOCIATIONS.schema)


WALL_GREY = "0.55"


def draw_walls(ax: Axes, walls_path: Path) -> None:
    """The floor plan's walls as grey bands of their thickness."""
    walls = floorplan.WALLS.read(walls_path, ["start", "end", "thickness_m"]).to_pylist()
    for w in walls:
        a, b = np.asarray(w["start"]), np.asarray(w["end"])
        d = b - a
        n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-9) * w["thickness_m"] / 2
        ax.add_patch(MplPolygon([a + n, b + n, b - n, a - n], closed=True, color=WALL_GREY, lw=0))


def draw_top_view(ax: Axes, objects: list[MapObject], names: list[str], walls: bool) -> None:
    """Footprints: active objects filled in their class colour (opacity by score) and labelled without
    overlaps, removed ones as dashed outlines; a legend of the classes shown and of the markers."""
    active = [o for o in objects if o.active]
    for o in objects:
        fp = box_corners(*o.box)[:4, :2]
        colour = class_colour(o.label_index)
        if o.active:
            ax.add_patch(MplPolygon(fp, closed=True, fc=(*colour, 0.25 + 0.6 * o.score), ec=colour, lw=1))
        else:
            ax.add_patch(MplPolygon(fp, closed=True, fill=False, ec="0.3", lw=0.8, ls="--"))
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    classes = sorted({o.label_index for o in active}, key=lambda k: names[k])
    keys = [Key(names[k], "patch", {"fc": (*class_colour(k), 0.6), "ec": class_colour(k)}) for k in classes]
    if len(active) < len(objects):
        keys.append(Key("removed (moved away)", "patch", {"fill": False, "ec": "0.3", "ls": "--"}))
    if walls:
        keys.append(Key("wall (floor plan)", "patch", {"fc": WALL_GREY, "lw": 0}))
    legend(ax, keys, title="class (opacity: score)")
    by_score = sorted(active, key=lambda o: -o.score)  # the surest objects get the best label spots
    place_labels(ax, [o.centre[:2] for o in by_score], [names[o.label_index] for o in by_score], fontsize=6)


def write_artifacts(
    out: Path,
    objects: list[MapObject],
    labels: list[str],
    links: list[tuple[int, int, int]],
    session: int,
    walls_path: Path | None,
) -> None:
    """Write every file of the object map into the stage folder `out`."""
    write_objects(OBJECTS.path(out), objects, labels)
    ASSOCIATIONS.write(associations_table(links, session), out)
    active = [o for o in objects if o.active]
    mesh = box_mesh(active)
    mesh.export(PLY.path(out))
    if active:
        trimesh.Scene([mesh]).export(GLB.path(out))
    else:  # trimesh refuses to export an empty scene; every map still gets the same files
        GLB.path(out).write_bytes(empty_glb())
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    ax.set_title(f"objects: {len(active)} in the map, {len(objects) - len(active)} removed (dashed)")
    if walls_path is not None:
        draw_walls(ax, walls_path)
    draw_top_view(ax, objects, entry_names(labels), walls=walls_path is not None)
    save(fig, PNG.path(out), dpi=150)
