"""The floor plan's files (issue item 8): walls/openings/rooms Parquet tables, a 3D mesh with thick walls
and holes, and SVG/PNG top views. Names and schemas: pipelines/io/tables/floorplan.py (docs/artifacts.md,
section "floorplan")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import shapely
import trimesh
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as MplPolygon

from pipelines.draw import Key, legend, place_labels, save
from pipelines.floorplan.refine import FloorPlan, PlanWall
from pipelines.io.tables.floorplan import MESH, OPENINGS, PNG, ROOMS, SVG, WALLS


def _fixed(values: list, n: int) -> pa.FixedSizeListArray:
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float64()), n)


def walls_table(plan: FloorPlan) -> pa.Table:
    w = plan.walls
    return pa.Table.from_arrays([
        pa.array([x.id for x in w], pa.int32()), _fixed([x.face.mean for x in w], 3),
        _fixed([x.face.cov for x in w], 9), _fixed([x.face.normal for x in w], 3),
        _fixed([x.start for x in w], 2), _fixed([x.end for x in w], 2),
        pa.array([x.z0 for x in w], pa.float64()), pa.array([x.z1 for x in w], pa.float64()),
        pa.array([x.thickness.value for x in w], pa.float64()),
        pa.array([None if not x.thickness.observed else x.thickness.std for x in w], pa.float64()),
        pa.array([x.thickness.observed for x in w], pa.bool_()), pa.array([x.frames for x in w], pa.int32()),
    ], schema=WALLS.schema)  # fmt: skip


def openings_table(plan: FloorPlan) -> pa.Table:
    o = plan.openings
    return pa.Table.from_arrays([
        pa.array([x.id for x in o], pa.int32()), pa.array([x.wall for x in o], pa.int32()),
        pa.array([x.kind for x in o], pa.string()),
        _fixed([x.start for x in o], 2), _fixed([x.end for x in o], 2),
        pa.array([x.z0 for x in o], pa.float64()), pa.array([x.z1 for x in o], pa.float64()),
        pa.array([float(np.linalg.norm(x.end - x.start)) for x in o], pa.float64()),
        pa.array([x.votes for x in o], pa.int32()),
    ], schema=OPENINGS.schema)  # fmt: skip


def rooms_table(plan: FloorPlan) -> pa.Table:
    r = plan.rooms
    return pa.Table.from_arrays([
        pa.array([x.id for x in r], pa.int32()),
        pa.array([x.polygon.tolist() for x in r], ROOMS.schema.field(1).type),
        pa.array([x.area for x in r], pa.float64()), pa.array([None] * len(r), pa.string()),
    ], schema=ROOMS.schema)  # fmt: skip


def _wall_pieces(wall: PlanWall) -> list[tuple[float, float, float, float]]:
    """(along0, along1, z0, z1) solid boxes of a wall around its openings."""
    L = wall.length
    u = (wall.end - wall.start) / max(L, 1e-9)
    spans = sorted(
        (
            float(np.clip((o.start - wall.start) @ u, 0, L)),
            float(np.clip((o.end - wall.start) @ u, 0, L)),
            o.z0,
            o.z1,
        )
        for o in wall.openings
    )
    spans = [(min(a, b), max(a, b), z0, z1) for a, b, z0, z1 in spans]
    pieces, cursor = [], 0.0
    for a0, a1, z0, z1 in spans:
        if a0 > cursor:
            pieces.append((cursor, a0, wall.z0, wall.z1))
        if z0 > wall.z0:
            pieces.append((a0, a1, wall.z0, z0))
        if z1 < wall.z1:
            pieces.append((a0, a1, z1, wall.z1))
        cursor = max(cursor, a1)
    if cursor < L:
        pieces.append((cursor, L, wall.z0, wall.z1))
    return pieces


def wall_mesh(plan: FloorPlan) -> trimesh.Trimesh:
    """Thick walls as boxes, cut around their openings."""
    meshes = []
    for w in plan.walls:
        u = (w.end - w.start) / max(w.length, 1e-9)
        yaw = float(np.arctan2(u[1], u[0]))
        for a0, a1, z0, z1 in _wall_pieces(w):
            box = trimesh.creation.box(extents=[a1 - a0, w.thickness.value, z1 - z0])
            T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
            T[:2, 3] = w.start + u * 0.5 * (a0 + a1)
            T[2, 3] = 0.5 * (z0 + z1)
            box.apply_transform(T)
            meshes.append(box)
    return trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()


WALL_OBSERVED, WALL_DEFAULT, DOOR, WINDOW, ROOM = "#333333", "#888888", "#b5651d", "#1f77ff", "#e8f0fa"
LEGEND = [
    Key("wall, measured thickness", "patch", {"fc": WALL_OBSERVED, "ec": "#111111", "lw": 0.3}),
    Key("wall, default thickness", "patch", {"fc": WALL_DEFAULT, "ec": "#111111", "lw": 0.3}),
    Key("door", "line", {"color": DOOR, "lw": 3.5}),
    Key("window", "line", {"color": WINDOW, "lw": 3.5}),
    Key("room (id, area)", "patch", {"fc": ROOM, "ec": "none"}),
]


def draw_top_view(plan: FloorPlan, ax: Axes) -> None:
    """Rooms (filled, labelled with id and area), walls as bands of their thickness (dark: measured,
    grey: the default), doors and windows along them, and the legend of all of it."""
    for r in plan.rooms:
        ax.add_patch(MplPolygon(r.polygon, closed=True, facecolor=ROOM, edgecolor="none", zorder=0))
    for w in plan.walls:
        u = (w.end - w.start) / max(w.length, 1e-9)
        nv = np.array([-u[1], u[0]]) * w.thickness.value / 2
        quad = [w.start + nv, w.end + nv, w.end - nv, w.start - nv]
        fill = WALL_OBSERVED if w.thickness.observed else WALL_DEFAULT
        ax.add_patch(MplPolygon(quad, closed=True, zorder=2, facecolor=fill, edgecolor="#111111", lw=0.3))
        for o in w.openings:
            ax.plot(*np.stack([o.start, o.end]).T, color=DOOR if o.kind == "door" else WINDOW, lw=3.5,
                    zorder=3, solid_capstyle="butt")  # fmt: skip
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    legend(ax, LEGEND)
    anchors = [shapely.Polygon(r.polygon).representative_point().coords[0] for r in plan.rooms]
    texts = [f"room {r.id}\n{r.area:.1f} m²" for r in plan.rooms]
    place_labels(ax, anchors, texts, fontsize=9, color="#334455")


def write_artifacts(plan: FloorPlan, out: Path) -> None:
    """Write every floor plan file into the stage folder `out`."""
    WALLS.write(walls_table(plan), out)
    OPENINGS.write(openings_table(plan), out)
    ROOMS.write(rooms_table(plan), out)
    wall_mesh(plan).export(MESH.path(out))
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    ax.set_title(
        f"floor plan: {len(plan.walls)} walls, {len(plan.openings)} openings, {len(plan.rooms)} rooms"
    )
    draw_top_view(plan, ax)
    save(fig, SVG.path(out), PNG.path(out))
