"""Walls and openings of a large home's plan (pipelines.synth.home_plan), and the furnished layout.

Walls are the plan's maximal boundary segments (procedural.boundary_edges: T-junctions resolved),
each naming the rooms it separates. Collinear pieces of one line share a thickness: one exterior
thickness for the house, one interior thickness drawn per line. Openings, in this order:
- each closet or pantry: a door of 0.6–0.75 m into its host room, its nearer jamb (the wall beside
  it, past the abutting wall's face) 8–20 cm;
- the plan's passages (1.2–2.4 m, door-less), the garage's wide door (2.4–4.8 m, from the garage
  floor) and the front door;
- doors on a spanning tree of the rooms the robot can enter (not closets, not the stepped garage),
  from the corridor, plus extra doors with `extra_door_probability / 2`; then one door from the
  garage into the house (from the house's floor: the step below it is wall);
- a window on every bay wall, and on other exterior walls with `window_probability`.
"""

from __future__ import annotations

import math

import numpy as np

from pipelines.synth.home_plan import Plan, compose_plan
from pipelines.synth.layout import Layout, Opening, Room, Wall
from pipelines.synth.procedural import Furnisher, boundary_edges, edge_wall

_MARGIN = 0.2  # doors and windows keep this far from wall ends (m), but closet doors (jambs)
_JAMB = (0.08, 0.2)
_CLOSET_DOOR = (0.6, 0.75)
_GARAGE_DOOR = (2.4, 4.8)
_PASSAGE = (1.2, 2.4)

_Edge = tuple[np.ndarray, np.ndarray, int, int | None]


def generate_home(config: dict, seed: int) -> Layout:
    """A furnished large home from the configuration's layout keys (docs/synth.md) and a seed."""
    rng = np.random.default_rng(seed)
    layout = home_layout(config, rng, f"home-large-{seed}")
    return layout.with_objects(Furnisher(layout, config, rng).furnish())


def home_layout(config: dict, rng: np.random.Generator, name: str) -> Layout:
    """The rooms and walls (with openings) of a large home, unfurnished."""
    plan = compose_plan(config, rng)
    height = float(rng.uniform(*config["ceiling_height"]))
    rooms = tuple(
        Room(i + 1, r.category, tuple(map(tuple, r.polygon.tolist())), height, r.floor_z)
        for i, r in enumerate(plan.rooms)
    )
    return Layout(name, rooms, _walls(plan, height, config, rng))


def _on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray, tol: float = 1e-4) -> bool:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - p)) < tol


def _thicknesses(edges: list[_Edge], exterior: float, config: dict, rng: np.random.Generator) -> list[float]:
    """One interior thickness per supporting line (collinear pieces match), the exterior one elsewhere."""
    per_line: dict[tuple, float] = {}
    out = []
    for a, b, _, nb in edges:
        if nb is None:
            out.append(exterior)
            continue
        angle = round(math.atan2(b[1] - a[1], b[0] - a[0]) % math.pi, 4)
        angle = 0.0 if angle >= round(math.pi, 4) else angle  # both directions of a line: one key
        key = (angle, round(float(np.array([-math.sin(angle), math.cos(angle)]) @ a), 3))
        out.append(per_line.setdefault(key, float(rng.uniform(*config["interior_thickness"]))))
    return out


class _Openings:
    """Openings per edge, placed under the rules of the module docstring."""

    def __init__(self, edges: list[_Edge], thickness: list[float], rng: np.random.Generator):
        self.edges, self.thickness, self.rng = edges, thickness, rng
        self.on: dict[int, list[tuple[str, tuple[float, float], tuple[float, float]]]] = {}

    def length(self, k: int) -> float:
        return float(np.linalg.norm(self.edges[k][1] - self.edges[k][0]))

    def between(self, i: int, j: int | None, segment: tuple | None = None) -> int:
        """The longest free edge between rooms i and j (j None: exterior), on `segment` if given (the
        plan guarantees one)."""
        ks = [
            k
            for k, (a, b, ci, nb) in enumerate(self.edges)
            if {ci, nb} == {i, j}
            and k not in self.on
            and (segment is None or _on_segment((a + b) / 2, *map(np.asarray, segment)))
        ]
        return max(ks, key=self.length)

    def add(
        self, k: int, kind: str, width: float, z: tuple[float, float], start: float | None = None
    ) -> None:
        """An opening of `width` on edge k from `start` along it (random within the margins if None)."""
        if start is None:
            margin = min(_MARGIN, (self.length(k) - width) / 2)
            start = self.rng.uniform(margin, max(margin, self.length(k) - margin - width))
        self.on.setdefault(k, []).append((kind, (round(start, 4), round(start + width, 4)), z))

    def closet_door(self, k: int, z: tuple[float, float]) -> None:
        """A narrow door near one end of edge k: its jamb past the abutting wall's face is 8–20 cm."""
        a, b = self.edges[k][:2]
        width = self.rng.uniform(*_CLOSET_DOOR)
        far_end = bool(self.rng.integers(2))
        end = b if far_end else a
        abutting = max(
            (
                t
                for j, ((p, q, *_), t) in enumerate(zip(self.edges, self.thickness, strict=True))
                if j != k and _on_segment(end, p, q)
            ),
            default=0.0,
        )
        offset = abutting / 2 + self.rng.uniform(*_JAMB)
        self.add(k, "door", width, z, self.length(k) - offset - width if far_end else offset)

    def window(self, k: int, height: float, bay: bool) -> None:
        """A window on edge k: as wide as a bay wall allows, or 0.8–1.8 m; its sill 0.55–0.9 m."""
        length = self.length(k)
        width = min(1.1, length - 0.3) if bay else self.rng.uniform(0.8, min(1.8, length - 2 * _MARGIN))
        self.add(k, "window", width, (float(self.rng.uniform(0.55, 0.9)), min(2.2, height - 0.15)))


def _walls(plan: Plan, height: float, config: dict, rng: np.random.Generator) -> tuple[Wall, ...]:
    """The plan's walls with their openings, placed in the module docstring's order."""
    rooms = plan.rooms
    edges = boundary_edges([r.polygon for r in rooms])
    thickness = _thicknesses(edges, plan.exterior_thickness, config, rng)
    ops = _Openings(edges, thickness, rng)
    door_h = min(2.05, height - 0.2)
    door_w = config["door_width"]
    for i, room in enumerate(rooms):
        if room.host is not None:
            ops.closet_door(ops.between(i, room.host), (0.0, door_h))
    linked = set()
    for i, j in plan.passages:
        k = ops.between(i, j)
        ops.add(
            k,
            "passage",
            rng.uniform(_PASSAGE[0], min(_PASSAGE[1], ops.length(k) - 2 * _MARGIN)),
            (0.0, door_h),
        )
        linked.add(frozenset((i, j)))
    garage = next(i for i, r in enumerate(rooms) if r.floor_z != rooms[0].floor_z)
    k = ops.between(garage, None, plan.garage_door)
    g_floor = rooms[garage].floor_z
    top = g_floor + min(rng.uniform(2.1, 2.3), height - 0.15 - g_floor)
    ops.add(
        k,
        "door",
        rng.uniform(_GARAGE_DOOR[0], min(_GARAGE_DOOR[1], ops.length(k) - 2 * _MARGIN)),
        (g_floor, top),
    )
    k = ops.between(0, None, plan.entrance)  # the front door: a corridor end may be narrow
    ops.add(k, "door", min(rng.uniform(*door_w), ops.length(k) - 0.3), (0.0, door_h))
    _spanning_doors(plan, ops, linked, config, rng, (0.0, door_h))
    into = [
        k
        for k, (_, _, ci, nb) in enumerate(edges)
        if garage in (ci, nb)
        and None not in (ci, nb)
        and rooms[ci if nb == garage else nb].host is None
        and ops.length(k) >= door_w[1] + 2 * _MARGIN
    ]
    ops.add(max(into, key=ops.length), "door", rng.uniform(*door_w), (0.0, door_h))
    bays = [
        k
        for k in range(len(edges))
        if any(_on_segment((edges[k][0] + edges[k][1]) / 2, a, b) for a, b in plan.bays)
    ]
    for k, (*_, nb) in enumerate(edges):
        if k in bays:
            ops.window(k, height, bay=True)
        elif (
            nb is None
            and k not in ops.on
            and ops.length(k) >= 1.4 + 2 * _MARGIN
            and rng.random() < config["window_probability"]
        ):
            ops.window(k, height, bay=False)
    walls, next_opening = [], 1
    for k, (a, b, ci, nb) in enumerate(edges):
        openings = []
        for kind, along, z in sorted(ops.on.get(k, []), key=lambda o: o[1]):
            openings.append(Opening(next_opening, kind, along, (round(z[0], 4), round(z[1], 4))))
            next_opening += 1
        walls.append(edge_wall(k, a, b, ci, nb, thickness[k], height, openings))
    return tuple(walls)


def _spanning_doors(
    plan: Plan, ops: _Openings, linked: set, config: dict, rng: np.random.Generator, z: tuple[float, float]
) -> None:
    """Doors on a BFS spanning tree (random order) of the enterable rooms, from the corridor (room 0)."""
    rooms = plan.rooms
    enterable = {i for i, r in enumerate(rooms) if r.host is None and r.floor_z == rooms[0].floor_z}
    door_w = config["door_width"]
    adjacency: dict[int, list[int]] = {}
    for k, (_, _, ci, nb) in enumerate(ops.edges):
        if {ci, nb} <= enterable and k not in ops.on and ops.length(k) >= door_w[1] + 2 * _MARGIN:
            adjacency.setdefault(ci, []).append(k)
            adjacency.setdefault(nb, []).append(k)
    visited, queue = {0}, [0]
    while queue:
        room = queue.pop(0)
        passages = [j for pair in linked if room in pair for j in pair if j != room and j not in visited]
        visited.update(passages)
        queue += passages
        for k in rng.permutation(adjacency.get(room, [])):
            ci, nb = ops.edges[k][2:]
            other = nb if ci == room else ci
            if other not in visited:
                visited.add(other)
                queue.append(other)
                ops.add(int(k), "door", rng.uniform(*door_w), z)
            elif int(k) not in ops.on and rng.random() < config["extra_door_probability"] / 2:
                ops.add(int(k), "door", rng.uniform(*door_w), z)
