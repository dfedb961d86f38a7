"""A building layout: rooms, walls with openings, objects. The input of the renderer (`semmap-layout/1`).

Procedural layouts and layout files (docs/layout-format.md) meet here, so a floor plan converted by
hand or by a script renders exactly like a generated one. Loading checks everything the renderer
relies on and reports the first problem as a BadInputError naming the file.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from pipelines.errors import BadInputError
from pipelines.io.tables.gt import PASSABLE_KINDS as PASSABLE_KINDS  # openings one walks through

FORMAT = "semmap-layout/1"
OPENING_KINDS = ("door", "window", "passage")
OBJECT_SHAPES = ("box", "table", "chair", "shelf")


@dataclass(frozen=True)
class Opening:
    """A hole in a wall: `along` = [start, end] distance from the wall's start point, `z` its height range.

    `kind`: door, window, or passage (a door-less opening from the floor, e.g. an archway).
    """

    id: int
    kind: str
    along: tuple[float, float]
    z: tuple[float, float]


@dataclass(frozen=True)
class Wall:
    """A vertical wall: centreline `start` → `end` (x, y), ±thickness/2 thick, from the floor to `height`.

    `rooms`: the ids of the rooms it separates (one for an exterior wall, two for an interior one);
    empty when the layout does not say. Its bottom is the lowest floor of those rooms (z = 0 if none).
    """

    id: int
    start: tuple[float, float]
    end: tuple[float, float]
    thickness: float
    height: float
    openings: tuple[Opening, ...] = ()
    rooms: tuple[int, ...] = ()

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def azimuth(self) -> float:
        """Direction of the centreline (radians, atan2 of end − start)."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])


@dataclass(frozen=True)
class Room:
    """A room: a simple polygon (x, y) along the wall centrelines, its category, its ceiling height
    (absolute z) and its floor height `floor_z` (0 but for a step, e.g. down into a garage)."""

    id: int
    category: str
    polygon: tuple[tuple[float, float], ...]
    height: float
    floor_z: float = 0.0


@dataclass(frozen=True)
class SceneObject:
    """An object instance: an oriented box (centre, size along its own x, y, z, yaw about world z).

    `shape` says how the box is filled when rendered (a solid box, or a table/chair/shelf made of
    parts inside it); `mesh` (a mesh file, relative to the layout file) replaces the shape: the
    mesh is rotated by yaw and moved to centre, and `size` must contain it.
    """

    instance: int
    label: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    room: int
    in_label_set: bool
    shape: str = "box"
    mesh: str | None = None
    distractor: bool = False


@dataclass(frozen=True)
class Layout:
    """Everything the renderer draws; `root` resolves mesh paths of layouts read from files."""

    name: str
    rooms: tuple[Room, ...]
    walls: tuple[Wall, ...]
    objects: tuple[SceneObject, ...] = ()
    root: Path | None = field(default=None, compare=False)

    @property
    def openings(self) -> list[tuple[Wall, Opening]]:
        return [(w, o) for w in self.walls for o in w.openings]

    def wall_bottom(self, wall: Wall) -> float:
        """z of a wall's bottom: the lowest floor of the rooms it separates (0 when it names none)."""
        return min(self._wall_floors(wall), default=0.0)

    def wall_top_floor(self, wall: Wall) -> float:
        """The highest floor of the rooms a wall separates (0 when it names none): the top of a step."""
        return max(self._wall_floors(wall), default=0.0)

    def _wall_floors(self, wall: Wall) -> list[float]:
        floors = {r.id: r.floor_z for r in self.rooms}
        return [floors[i] for i in wall.rooms if i in floors]

    def with_objects(self, objects: tuple[SceneObject, ...]) -> Layout:
        return replace(self, objects=tuple(objects))

    def transformed(self, offset: tuple[float, float], yaw: float) -> Layout:
        """The same layout in another frame: every x, y rotated by `yaw` (rad) about z, then moved by
        `offset`; object yaws turn by `yaw`; heights, floors, thicknesses and openings stay."""
        c, s = math.cos(yaw), math.sin(yaw)

        def xy(p: tuple[float, ...]) -> tuple[float, float]:
            return (c * p[0] - s * p[1] + offset[0], s * p[0] + c * p[1] + offset[1])

        return replace(
            self,
            rooms=tuple(replace(r, polygon=tuple(xy(p) for p in r.polygon)) for r in self.rooms),
            walls=tuple(replace(w, start=xy(w.start), end=xy(w.end)) for w in self.walls),
            objects=tuple(
                replace(o, centre=(*xy(o.centre), o.centre[2]), yaw=o.yaw + yaw) for o in self.objects
            ),
        )

    def to_json(self, *, objects: bool = True) -> dict[str, Any]:
        data: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "rooms": [asdict(r) for r in self.rooms],
            "walls": [asdict(w) for w in self.walls],
        }
        if objects:
            data["objects"] = [asdict(o) for o in self.objects]
        return json.loads(json.dumps(data))  # tuples → lists

    def save(self, path: Path, *, objects: bool = True) -> None:
        path.write_text(json.dumps(self.to_json(objects=objects), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path, labels: tuple[str, ...] = ()) -> Layout:
        """Read and check a layout file; objects whose label is in `labels` are in the label set."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise BadInputError(path, "missing") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInputError(path, f"not valid JSON ({exc})") from None
        try:
            layout = _parse(data, path.parent.resolve(), set(labels))
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInputError(path, _problem(exc)) from None
        problem = layout_problem(layout)
        if problem:
            raise BadInputError(path, problem)
        return layout


def _problem(exc: Exception) -> str:
    if isinstance(exc, KeyError):
        return f"missing key {exc.args[0]!r}"
    return str(exc)


def _num(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{what} must be a finite number, got {v!r}")
    return float(v)


def _vec(v: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise ValueError(f"{what} must be a list of {n} numbers, got {v!r}")
    return tuple(_num(x, what) for x in v)


def _id(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{what} must be an integer, got {v!r}")
    return v


def _ids(v: Any, what: str) -> tuple[int, ...]:
    if not isinstance(v, list | tuple):
        raise ValueError(f"{what} must be a list of room ids, got {v!r}")
    return tuple(_id(x, what) for x in v)


def _items(data: dict, key: str) -> list[dict]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise ValueError(f"{key!r} must be a list of objects")
    return items


def _parse(data: Any, root: Path, labels: set[str]) -> Layout:
    if not isinstance(data, dict):
        raise ValueError("must hold a JSON object")
    if data.get("format") != FORMAT:
        raise ValueError(f"unknown format {data.get('format')!r} (expected {FORMAT!r})")
    rooms = tuple(
        Room(
            _id(r["id"], "room id"),
            str(r["category"]),
            tuple(_vec(p, 2, f"room {r['id']} polygon vertex") for p in r["polygon"]),
            _num(r["height"], f"room {r['id']} height"),
            _num(r.get("floor_z", 0.0), f"room {r['id']} floor_z"),
        )
        for r in _items(data, "rooms")
    )
    walls = tuple(
        Wall(
            _id(w["id"], "wall id"),
            _vec(w["start"], 2, f"wall {w['id']} start"),
            _vec(w["end"], 2, f"wall {w['id']} end"),
            _num(w["thickness"], f"wall {w['id']} thickness"),
            _num(w["height"], f"wall {w['id']} height"),
            tuple(
                Opening(
                    _id(o["id"], "opening id"),
                    str(o["kind"]),
                    _vec(o["along"], 2, f"opening {o['id']} along"),
                    _vec(o["z"], 2, f"opening {o['id']} z"),
                )
                for o in _items(w, "openings")
            ),
            _ids(w.get("rooms", []), f"wall {w['id']} rooms"),
        )
        for w in _items(data, "walls")
    )
    objects = tuple(
        SceneObject(
            instance=_id(o["instance"], "object instance"),
            label=str(o["label"]),
            centre=_vec(o["centre"], 3, f"object {o['instance']} centre"),
            size=_vec(o["size"], 3, f"object {o['instance']} size"),
            yaw=_num(o.get("yaw", 0.0), f"object {o['instance']} yaw"),
            room=_id(o.get("room", 0), f"object {o['instance']} room"),
            in_label_set=bool(o.get("in_label_set", str(o["label"]) in labels)),
            shape=str(o.get("shape", "box")),
            mesh=None if o.get("mesh") is None else str(o["mesh"]),
            distractor=bool(o.get("distractor", False)),
        )
        for o in _items(data, "objects")
    )
    return Layout(str(data.get("name", "layout")), rooms, walls, objects, root)


def layout_problem(layout: Layout) -> str | None:
    """The first reason this layout cannot be rendered, or None."""
    if not layout.rooms:
        return "a layout needs at least one room"
    for kind, ids in (
        ("room", [r.id for r in layout.rooms]),
        ("wall", [w.id for w in layout.walls]),
        ("opening", [o.id for _, o in layout.openings]),
        ("object instance", [o.instance for o in layout.objects]),
    ):
        dup = {i for i in ids if ids.count(i) > 1}
        if dup:
            return f"duplicate {kind} ids: {sorted(dup)}"
    room_ids = {r.id for r in layout.rooms}
    for r in layout.rooms:
        if len(r.polygon) < 3:
            return f"room {r.id}: a polygon needs at least 3 vertices"
        if abs(polygon_area(r.polygon)) < 1e-6:
            return f"room {r.id}: polygon has no area"
        if r.height <= r.floor_z:
            return f"room {r.id}: height must lie above its floor (floor_z {r.floor_z})"
    for w in layout.walls:
        if w.length < 1e-3:
            return f"wall {w.id}: start and end coincide"
        if w.thickness <= 0 or w.height <= 0:
            return f"wall {w.id}: thickness and height must be positive"
        if not 1 <= len(set(w.rooms)) == len(w.rooms) <= 2 and w.rooms:
            return f"wall {w.id}: rooms must name one or two different rooms, got {list(w.rooms)}"
        if set(w.rooms) - room_ids:
            return f"wall {w.id}: unknown rooms {sorted(set(w.rooms) - room_ids)}"
        bottom = layout.wall_bottom(w)
        for o in w.openings:
            if o.kind not in OPENING_KINDS:
                return f"opening {o.id}: kind must be one of {', '.join(OPENING_KINDS)}, got {o.kind!r}"
            if not 0 <= o.along[0] < o.along[1] <= w.length + 1e-9:
                return f"opening {o.id}: along {list(o.along)} must lie within the wall (0 to {w.length:.3f})"
            if not bottom - 1e-9 <= o.z[0] < o.z[1] <= w.height + 1e-9:
                return (
                    f"opening {o.id}: z {list(o.z)} must lie within the wall ({bottom:g} to {w.height:.3f})"
                )
        spans = sorted(o.along for o in w.openings)
        if any(a[1] > b[0] for a, b in itertools.pairwise(spans)):
            return f"wall {w.id}: openings overlap"
    for o in layout.objects:
        if o.instance < 1:
            return f"object {o.instance}: instance ids start at 1 (0 means no object)"
        if min(o.size) <= 0:
            return f"object {o.instance}: size must be positive"
        if o.shape not in OBJECT_SHAPES:
            return f"object {o.instance}: shape must be one of {', '.join(OBJECT_SHAPES)}, got {o.shape!r}"
        if o.room not in room_ids and o.room != 0:
            return f"object {o.instance}: unknown room {o.room}"
        if o.mesh is not None and not (Path(layout.root or ".") / o.mesh).is_file():
            return f"object {o.instance}: mesh file {o.mesh!r} not found"
    return None


def polygon_area(polygon: tuple[tuple[float, float], ...] | list) -> float:
    """Signed area (shoelace; positive when counter-clockwise)."""
    xs, ys = zip(*polygon, strict=True)
    return 0.5 * sum(xs[i - 1] * ys[i] - xs[i] * ys[i - 1] for i in range(len(xs)))
