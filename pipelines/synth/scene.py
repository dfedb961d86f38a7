"""Triangle meshes of a layout for ray casting, with a per-triangle table of what each triangle belongs to.

Walls are boxes around their centreline from their bottom (the lowest floor of their rooms) to their
height, cut into pieces around their openings (beside, below and above each hole; passages are holes
like doors), and lengthened at corners so the joints close. Floor (at the room's floor_z) and ceiling
are one polygon per room; a step between two floors shows as the wall under a door or a riser. Objects
are boxes, box assemblies (table, chair, shelf) inside their box, or meshes.
Every triangle points to an *element* (a wall, a room's floor or ceiling, or an object); elements
carry the stuff class, the instance id, an albedo and the texture axes of the material.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from pipelines.synth.layout import Layout, SceneObject, Wall, polygon_area

STUFF_NONE, STUFF_WALL, STUFF_FLOOR, STUFF_CEILING = 0, 1, 2, 3
KIND_NAMES = {STUFF_NONE: "object", STUFF_WALL: "wall", STUFF_FLOOR: "floor", STUFF_CEILING: "ceiling"}
TEXEL_M = 0.01  # texture texel size on every surface (m); the texture's finest detail is a few texels
_RISER_M = 0.01  # thickness of the step face under an opening between floors of different heights

_UNIT_BOX = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_BOX_FACES = np.array(
    [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
     [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
)  # fmt: skip


@dataclass
class SceneMesh:
    """All triangles of a layout and, per element, what it is (arrays indexed by element)."""

    vertices: np.ndarray  # (V, 3) float32
    triangles: np.ndarray  # (T, 3) uint32
    tri_element: np.ndarray  # (T,) int32
    stuff: np.ndarray  # (E,) uint8: STUFF_* (0 for objects)
    instance: np.ndarray  # (E,) int32: object instance id, 0 otherwise
    ref: np.ndarray  # (E,) int32: wall id, room id (floor, ceiling) or instance id
    albedo: np.ndarray  # (E, 3) float32 in [0, 1]
    tri_u: np.ndarray  # (T, 3) float32: texture u axis in texels per metre
    tri_v: np.ndarray  # (T, 3) float32
    tri_offset: np.ndarray  # (T, 2) float32: texel coordinates (u, v) = (p·tri_u, p·tri_v) + tri_offset
    opening_vertices: np.ndarray  # (V', 3) float32: one quad per opening, across its hole
    opening_triangles: np.ndarray  # (T', 3) uint32
    opening_ids: np.ndarray  # (T',) int32


def boxes(centres: np.ndarray, sizes: np.ndarray, yaws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8N, 3) and triangles (12N, 3) of N boxes rotated by yaw about z."""
    c, s = np.cos(yaws), np.sin(yaws)  # synth's own on purpose: pipelines/synth/__init__.py
    R = np.zeros((len(yaws), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    local = _UNIT_BOX[None] * sizes[:, None, :]
    verts = np.einsum("nij,nkj->nki", R, local) + centres[:, None, :]
    tris = _BOX_FACES[None] + 8 * np.arange(len(yaws))[:, None, None]
    return verts.reshape(-1, 3), tris.reshape(-1, 3)


def triangulate_polygon(polygon: np.ndarray) -> np.ndarray:
    """(K, 3) vertex indices of a simple polygon's triangles, by ear clipping.

    trimesh's polygon triangulation needs shapely or mapbox-earcut, which semmap does not depend on;
    room polygons have few vertices, so the O(n²) ear clipping is instant.
    """
    poly = np.asarray(polygon, float)
    idx = list(range(len(poly)))
    if polygon_area(poly) < 0:
        idx.reverse()
    out = []
    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if (b - a)[0] * (c - b)[1] - (b - a)[1] * (c - b)[0] <= 1e-12:
                continue  # reflex or flat corner
            others = poly[[j for j in idx if j not in (i0, i1, i2)]]
            if len(others) and _in_triangle(others, a, b, c).any():
                continue
            out.append((i0, i1, i2))
            idx.pop(k)
            break
        else:  # degenerate (collinear) remainder: drop a vertex
            idx.pop(0)
    out.append(tuple(idx))
    return np.array(out, dtype=np.int64)


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    def side(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])

    return (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)


def _end_extensions(layout: Layout) -> dict[int, tuple[float, float]]:
    """How far to lengthen each wall at its start and end: half the thickest wall meeting it at an angle."""
    ends = {}
    for w in layout.walls:
        ext = []
        for p, q in ((w.start, w.end), (w.end, w.start)):
            u = (np.asarray(q) - p) / w.length
            best = 0.0
            for o in layout.walls:
                if o.id == w.id:
                    continue
                for op in (o.start, o.end):
                    if np.linalg.norm(np.asarray(op) - p) < 1e-3:
                        v = (np.asarray(o.end) - o.start) / o.length
                        if abs(u[0] * v[1] - u[1] * v[0]) > 0.05:
                            best = max(best, o.thickness / 2)
            ext.append(best)
        ends[w.id] = (ext[0], ext[1])
    return ends


def _wall_pieces(wall: Wall, ext: tuple[float, float], bottom: float, step: float) -> np.ndarray:
    """(K, 5) boxes (along start, along end, z0, z1, thickness) of the solid parts of a wall from `bottom`.

    Under an opening that starts below `step` (the higher floor of the wall's rooms) a thin riser on the
    centreline closes the step between the two floors, so no ray passes under the higher floor's edge.
    """
    spans = sorted((o.along, o.z) for o in wall.openings)
    cuts = [-ext[0], *[v for along, _ in spans for v in along], wall.length + ext[1]]
    t, h = wall.thickness, wall.height
    pieces = [(s0, s1, bottom, h, t) for s0, s1 in zip(cuts[::2], cuts[1::2], strict=True) if s1 > s0]
    for (s0, s1), (z0, z1) in spans:
        pieces += [(s0, s1, bottom, z0, t)] * (z0 > bottom + 1e-6) + [(s0, s1, z1, h, t)] * (z1 < h - 1e-6)
        pieces += [(s0, s1, z0, step, min(t, _RISER_M))] * (z0 < step - 1e-6)
    return np.array(pieces, float)


def _object_parts(obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
    """Part boxes of an object in its own frame: centres (K, 3) and sizes (K, 3)."""
    sx, sy, sz = obj.size
    leg = min(0.05, sx / 6, sy / 6)
    lx, ly = sx / 2 - leg / 2, sy / 2 - leg / 2
    legs = [([x, y], [leg, leg]) for x in (-lx, lx) for y in (-ly, ly)]
    if obj.shape == "table":
        top = min(0.05, sz * 0.1)
        parts = [([0, 0, sz / 2 - top / 2], [sx, sy, top])]
        parts += [([*xy, -top / 2], [*wh, sz - top]) for xy, wh in legs]
    elif obj.shape == "chair":
        seat_z, seat_t = sz * 0.5, 0.05
        parts = [([0, 0, seat_z - sz / 2 - seat_t / 2], [sx, sy, seat_t])]
        parts += [([*xy, (seat_z - seat_t) / 2 - sz / 2], [*wh, seat_z - seat_t]) for xy, wh in legs]
        parts += [([0, -sy / 2 + 0.025, seat_z / 2], [sx, 0.05, sz - seat_z])]
    elif obj.shape == "shelf":
        board = 0.025
        parts = [([x, 0, 0], [board, sy, sz]) for x in (-sx / 2 + board / 2, sx / 2 - board / 2)]
        parts += [([0, -sy / 2 + 0.005, 0], [sx, 0.01, sz])]
        parts += [
            ([0, 0, z], [sx - 2 * board, sy, board])
            for z in np.linspace(-sz / 2 + board / 2, sz / 2 - board / 2, 5)
        ]
    else:
        parts = [([0, 0, 0], [sx, sy, sz])]
    centres, sizes = (np.array([p[i] for p in parts], float) for i in (0, 1))
    return centres, sizes


class _Builder:
    """Collects triangles element by element."""

    def __init__(self, seed: int, distinct_faces: bool = False):
        self.rng = np.random.default_rng(seed)
        self.distinct_faces = distinct_faces
        self.verts: list[np.ndarray] = []
        self.tris: list[np.ndarray] = []
        self.tri_elem: list[np.ndarray] = []
        self.elements: list[tuple[int, int, int, np.ndarray, float]] = []  # stuff, instance, ref, albedo, yaw
        self.n_verts = 0

    def add(
        self,
        verts: np.ndarray,
        tris: np.ndarray,
        stuff: int,
        instance: int,
        ref: int,
        albedo: np.ndarray,
        yaw: float,
    ) -> None:
        self.verts.append(verts)
        self.tris.append(tris + self.n_verts)
        self.tri_elem.append(np.full(len(tris), len(self.elements), np.int32))
        self.elements.append((stuff, instance, ref, albedo, yaw))
        self.n_verts += len(verts)

    def build(self, openings: tuple[np.ndarray, np.ndarray, np.ndarray]) -> SceneMesh:
        V = np.concatenate(self.verts)
        T = np.concatenate(self.tris)
        tri_elem = np.concatenate(self.tri_elem)
        stuff, inst, ref, albedo, yaw = (np.array([e[i] for e in self.elements]) for i in range(5))
        n = triangle_normals(V, T)
        ty = yaw[tri_elem]
        flat = np.abs(n[:, 2]) > 0.7
        horiz = np.cross([0.0, 0.0, 1.0], n)
        horiz /= np.linalg.norm(horiz, axis=1, keepdims=True) + 1e-12
        u = np.where(flat[:, None], np.stack([np.cos(ty), np.sin(ty), 0 * ty], 1), horiz) / TEXEL_M
        v = np.where(flat[:, None], np.stack([-np.sin(ty), np.cos(ty), 0 * ty], 1), [0.0, 0.0, 1.0]) / TEXEL_M
        # texel coordinates p·u + offset equal a random offset at the element's centroid, so they stay
        # far below 2¹⁵ (the fixed-point range of OpenCV's remap) at any world coordinates
        count = np.bincount(tri_elem, minlength=len(self.elements))[:, None]
        centroid = np.stack([np.bincount(tri_elem, V[T[:, 0], i], len(self.elements)) for i in range(3)], 1)
        centroid = (centroid / np.maximum(count, 1))[tri_elem]
        offsets = self.rng.uniform(0, 4096, (len(self.elements), 2))[tri_elem]
        offsets -= np.stack([(centroid * u).sum(1), (centroid * v).sum(1)], 1)
        if self.distinct_faces:  # opposite faces of an element would otherwise show the same pattern
            offsets += _face_sector(n, flat)[:, None] * np.array([1031.0, 2063.0])
        return SceneMesh(
            V.astype(np.float32),
            T.astype(np.uint32),
            tri_elem,
            stuff.astype(np.uint8),
            inst.astype(np.int32),
            ref.astype(np.int32),
            albedo.astype(np.float32),
            u.astype(np.float32),
            v.astype(np.float32),
            offsets.astype(np.float32),
            *openings,
        )


def triangle_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T, 3) unit normals (float64) of triangles, oriented by their winding."""
    V = np.asarray(vertices, np.float64)
    n = np.cross(V[triangles[:, 1]] - V[triangles[:, 0]], V[triangles[:, 2]] - V[triangles[:, 0]])
    return n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-12)


def _face_sector(n: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """0–3: the azimuth quadrant of a vertical face's normal; 4/5: downward/upward flat faces."""
    quadrant = np.rint(np.arctan2(n[:, 1], n[:, 0]) / (np.pi / 2)).astype(int) % 4
    return np.where(flat, 4 + (n[:, 2] > 0), quadrant)


def build_scene(layout: Layout, seed: int = 0, distinct_faces: bool = False) -> SceneMesh:
    """The layout's triangles, elements and opening quads (deterministic for a seed). `distinct_faces`:
    each side of a wall or box gets its own texture offset (else both sides show the same pattern)."""
    b = _Builder(seed, distinct_faces)
    ext = _end_extensions(layout)
    for w in layout.walls:
        pieces = _wall_pieces(w, ext[w.id], layout.wall_bottom(w), layout.wall_top_floor(w))
        a = np.asarray(w.start)
        u = (np.asarray(w.end) - a) / w.length
        along = (pieces[:, 0] + pieces[:, 1]) / 2
        centres = np.column_stack([a + along[:, None] * u, (pieces[:, 2] + pieces[:, 3]) / 2])
        sizes = np.column_stack([pieces[:, 1] - pieces[:, 0], pieces[:, 4], pieces[:, 3] - pieces[:, 2]])
        verts, tris = boxes(centres, sizes, np.full(len(pieces), w.azimuth))
        b.add(verts, tris, STUFF_WALL, 0, w.id, b.rng.uniform(0.55, 0.9, 3), w.azimuth)
    for r in layout.rooms:
        poly = np.asarray(r.polygon, float)
        tri = triangulate_polygon(poly)
        for z, stuff, albedo in (
            (r.floor_z, STUFF_FLOOR, b.rng.uniform([0.35, 0.25, 0.15], [0.7, 0.55, 0.4])),
            (r.height, STUFF_CEILING, b.rng.uniform(0.75, 0.95, 3)),
        ):
            b.add(np.column_stack([poly, np.full(len(poly), z)]), tri, stuff, 0, r.id, albedo, 0.0)
    for obj in layout.objects:
        verts, tris = _object_geometry(layout, obj)
        b.add(verts, tris, STUFF_NONE, obj.instance, obj.instance, _class_colour(obj.label, b.rng), obj.yaw)
    return b.build(_opening_quads(layout))


def _object_geometry(layout: Layout, obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.cos(obj.yaw), np.sin(obj.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if obj.mesh is not None:
        mesh = trimesh.load(layout.root / obj.mesh, force="mesh")
        return np.asarray(mesh.vertices) @ R.T + obj.centre, np.asarray(mesh.faces)
    centres, sizes = _object_parts(obj)
    return boxes(centres @ R.T + obj.centre, sizes, np.full(len(sizes), obj.yaw))


def _class_colour(label: str, rng: np.random.Generator) -> np.ndarray:
    """A colour per class (stable across scenes) with a little per-instance variation."""
    base = np.random.default_rng(sum(map(ord, label)) * 7919 + len(label)).uniform(0.2, 0.9, 3)
    return np.clip(base + rng.uniform(-0.08, 0.08, 3), 0, 1)


def _opening_quads(layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One vertical quad per opening on the wall's centreline plane, to tell which hole a ray passes."""
    verts, tris, ids = [], [], []
    for wall, op in layout.openings:
        a = np.asarray(wall.start)
        u = (np.asarray(wall.end) - a) / wall.length
        p0, p1 = a + u * op.along[0], a + u * op.along[1]
        quad = np.array([[*p0, op.z[0]], [*p1, op.z[0]], [*p1, op.z[1]], [*p0, op.z[1]]])
        tris.append(np.array([[0, 1, 2], [0, 2, 3]]) + 4 * len(verts))
        verts.append(quad)
        ids += [op.id, op.id]
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros(0, np.int32)
    return (
        np.concatenate(verts).astype(np.float32),
        np.concatenate(tris).astype(np.uint32),
        np.array(ids, np.int32),
    )
