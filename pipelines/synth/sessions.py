"""The second visit of `semmap synth`: the same building, with a share of its objects changed.

Long-term consistency (objects that moved must leave the map, new ones enter it) is measured on two
sessions of one layout. `change_objects` moves, removes and adds objects in the proportions of
CHANGE_SHARES and returns the list of changes, which becomes gt/changes.json of the second session.

A moved object keeps its class, size and kind of placement: on a support (another support, possibly
in another room), against a wall (another wall, same height), or free on the floor (any yaw). A new
pose is accepted when the footprint lies in the room, crosses no wall, keeps door and window zones
free, overlaps no other object at the same height, and leaves the doors connected for the robot.
Objects that carry others are never moved or removed (their load would float). Added objects are
drawn from the catalog's table of the room's category, with new instance ids.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from pipelines.synth.catalog import CLASSES, ROOM_TABLE, in_label_set
from pipelines.synth.grid import Grid, box_corners, wall_pieces_2d
from pipelines.synth.layout import PASSABLE_KINDS, Layout, Room, SceneObject, Wall, polygon_area
from pipelines.synth.procedural import convex_overlap

CHANGE_SHARES = {"moved": 0.5, "removed": 0.25, "added": 0.25}  # of round(fraction · objects) changes
SAME_ROOM_PROBABILITY = 0.5  # a moved object stays in its room this often, else goes to another
TRIES = 80  # poses tried per object before giving up on it
ADD_TRIES = 20  # (room, class) draws per addition before giving up
ROBOT_RADIUS_M = 0.25  # clearance the robot needs between the doors
GRID_RES_M = 0.05  # raster of the door-connectivity check
SUPPORT_TOL_M = 0.02  # an object rests on another when its bottom is this close to the other's top
WALL_GAP_M = 0.05  # an object this close to a wall stands against it
MOUNT_BOTTOM_M = 0.3  # wall objects whose bottom is higher are hung, not standing
DOOR_ZONE_M = (0.2, 1.8)  # free zone at a door: extra width, depth across the wall
MOUNT_ZONE_M = (0.1, 0.6)  # no hung object next to an opening: extra width, depth
FLOOR_LEVEL_M = 1.0  # objects lower than this block the robot (Grid.free_space's default)
MIN_MOVE_M = 0.5  # a moved object's centre goes at least this far


def change_objects(layout: Layout, fraction: float, seed: int) -> tuple[Layout, list[dict]]:
    """The layout of the second visit and one dict per change (see the module docstring)."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"change fraction must be in [0, 1], got {fraction}")
    return _Editor(layout, np.random.default_rng(seed)).change(round(fraction * len(layout.objects)))


def _bottom_top(obj: SceneObject) -> tuple[float, float]:
    return obj.centre[2] - obj.size[2] / 2, obj.centre[2] + obj.size[2] / 2


def _footprint(obj: SceneObject) -> np.ndarray:
    return box_corners(np.asarray(obj.centre), np.asarray(obj.size), obj.yaw)


def _ccw(room: Room) -> np.ndarray:
    poly = np.asarray(room.polygon, float)
    return poly if polygon_area(room.polygon) > 0 else poly[::-1]


class _Editor:
    """Applies changes one by one to a working set of objects, checking every new pose."""

    def __init__(self, layout: Layout, rng: np.random.Generator):
        self.layout, self.rng = layout, rng
        self.objects = {o.instance: o for o in layout.objects}
        self.rooms = {r.id: r for r in layout.rooms}
        self.walls = [p for w in layout.walls for p in wall_pieces_2d(w, kinds=())]
        self.door_zones, self.mount_zones = [], []
        for wall, op in layout.openings:
            a, u = np.asarray(wall.start), (np.asarray(wall.end) - wall.start) / wall.length
            centre, width = a + u * sum(op.along) / 2, op.along[1] - op.along[0]
            if op.kind in PASSABLE_KINDS:
                zone = np.array([width + DOOR_ZONE_M[0], DOOR_ZONE_M[1]])
                self.door_zones.append(box_corners(centre, zone, wall.azimuth))
            zone = np.array([width + MOUNT_ZONE_M[0], MOUNT_ZONE_M[1]])
            self.mount_zones.append(box_corners(centre, zone, wall.azimuth))
        self.doors = [
            np.asarray(w.start) + (np.asarray(w.end) - w.start) * sum(o.along) / 2 / w.length
            for w, o in layout.openings
            if o.kind in PASSABLE_KINDS
        ]
        self.grid = Grid.around(layout, GRID_RES_M)
        self.door_groups = self._door_groups(layout.objects)
        self.next_id = max(self.objects, default=0) + 1

    # -- the changes ---------------------------------------------------------------------------
    def change(self, n: int) -> tuple[Layout, list[dict]]:
        n_move = round(n * CHANGE_SHARES["moved"])
        n_remove = round(n * CHANGE_SHARES["removed"])
        loaded = {s.instance for o in self.objects.values() if (s := self._support(o)) is not None}
        free = [i for i in sorted(self.objects) if i not in loaded]
        order = [free[i] for i in self.rng.permutation(len(free))]
        n_remove = min(n_remove, len(order))
        changes = [self._record(self.objects.pop(i), None, "removed") for i in order[:n_remove]]
        for inst in order[n_remove:]:
            if len(changes) == n_remove + n_move:
                break
            old = self.objects[inst]
            new = self._relocate(old)
            if new is not None:
                self.objects[inst] = new
                changes.append(self._record(old, new, "moved"))
        for _ in range(ADD_TRIES * n):  # moves that found no place become additions
            if len(changes) == n:
                break
            new = self._add()
            if new is not None:
                self.objects[new.instance] = new
                changes.append(self._record(None, new, "added"))
        return self.layout.with_objects(tuple(self.objects.values())), changes

    @staticmethod
    def _record(old: SceneObject | None, new: SceneObject | None, kind: str) -> dict:
        obj = new or old
        return {
            "instance": obj.instance,
            "label": obj.label,
            "change": kind,
            "old_centre": None if old is None else list(old.centre),
            "old_size": None if old is None else list(old.size),
            "old_yaw": None if old is None else float(old.yaw),
            "new_centre": None if new is None else list(new.centre),
            "old_room": None if old is None else old.room,
            "new_room": None if new is None else new.room,
        }

    def _relocate(self, obj: SceneObject) -> SceneObject | None:
        """A new pose of the same kind of placement, in the same room or, half the time, another."""
        support = self._support(obj)
        if support is not None:
            placement, z = "on", obj.size[2] / 2
        elif self._against_wall(obj):
            placement, z = "wall", obj.centre[2] - self._floor(obj.room)
        else:
            placement, z = "floor", obj.centre[2] - self._floor(obj.room)
        others = [r for r in sorted(self.rooms) if r != obj.room]
        stay = not others or self.rng.random() < SAME_ROOM_PROBABILITY
        room = obj.room if stay else int(self.rng.choice(others))
        del self.objects[obj.instance]  # it must not collide with, or stand on, itself
        new = self._place(obj, room, placement, z, away_from=np.asarray(obj.centre))
        self.objects[obj.instance] = obj
        return new

    def _add(self) -> SceneObject | None:
        """A new object of a class the room's category is furnished with, placed as the catalog says."""
        room = self.rooms[int(self.rng.choice(sorted(self.rooms)))]
        names = [row[0] for row in ROOM_TABLE.get(room.category, [])] or sorted(CLASSES)
        label = str(self.rng.choice(names))
        cls = CLASSES[label]
        size = np.asarray(cls.size) * self.rng.uniform(1 - cls.jitter, 1 + cls.jitter, 3)
        placement = {"mount": "wall", "beside": "floor"}.get(cls.placement, cls.placement)
        proto = SceneObject(
            instance=self.next_id,
            label=label,
            centre=(0.0, 0.0, cls.z + size[2] / 2),
            size=tuple(np.round(size, 4).tolist()),
            yaw=0.0,
            room=room.id,
            in_label_set=in_label_set(label),
            shape=cls.shape,
        )
        new = self._place(proto, room.id, placement, proto.centre[2])
        if new is not None:
            self.next_id += 1
        return new

    # -- placement -----------------------------------------------------------------------------
    def _place(
        self, obj: SceneObject, room_id: int, placement: str, z: float, away_from: np.ndarray | None = None
    ) -> SceneObject | None:
        """Try TRIES poses of `placement` in the room (MIN_MOVE_M from `away_from`); the first valid one.
        `z`: the centre's height above the room's floor (above the support's top for `on`)."""
        room = self.rooms[room_id]
        size = np.asarray(obj.size)
        supports = [s for s in self.objects.values() if s.room == room_id and self._can_carry(s, size)]
        if placement == "on" and not supports:
            return None
        for _ in range(TRIES):
            pose = self._propose(size, room, placement, z, supports)
            if pose is None:
                continue
            centre, yaw, support = pose
            if away_from is not None and np.linalg.norm(centre - away_from) < MIN_MOVE_M:
                continue
            cand = replace(
                obj, centre=tuple(np.round(centre, 4).tolist()), yaw=round(float(yaw), 5), room=room_id
            )
            if self._valid(cand, room, placement, support):
                return cand
        return None

    def _propose(
        self, size: np.ndarray, room: Room, placement: str, z: float, supports: list[SceneObject]
    ) -> tuple[np.ndarray, float, SceneObject | None] | None:
        """A random pose (centre, yaw, support) of the placement's kind, or None when this try cannot fit."""
        if placement == "on":
            sup = supports[int(self.rng.integers(len(supports)))]
            room_for = (np.asarray(sup.size[:2]) - np.abs(size[:2]) - 0.02) / 2
            c, s = np.cos(sup.yaw), np.sin(sup.yaw)
            local = self.rng.uniform(-room_for, room_for)
            xy = np.asarray(sup.centre[:2]) + np.array([[c, -s], [s, c]]) @ local
            top = _bottom_top(sup)[1]
            return np.array([*xy, top + z]), sup.yaw + self.rng.uniform(-0.3, 0.3), sup
        poly = _ccw(room)
        if placement == "wall":
            edges = np.roll(poly, -1, axis=0) - poly
            lengths = np.linalg.norm(edges, axis=1)
            k = int(self.rng.choice(len(poly), p=lengths / lengths.sum()))
            if lengths[k] < size[0]:
                return None
            u = edges[k] / lengths[k]
            foot = poly[k] + u * self.rng.uniform(size[0] / 2, lengths[k] - size[0] / 2)
            half_t = max((_half_thickness_at(foot, w) for w in self.layout.walls), default=0.0)
            xy = foot + np.array([-u[1], u[0]]) * (half_t + size[1] / 2 + 0.01)
            return np.array([*xy, room.floor_z + z]), float(np.arctan2(u[1], u[0])), None
        xy = self.rng.uniform(poly.min(axis=0), poly.max(axis=0))
        return np.array([*xy, room.floor_z + z]), self.rng.uniform(-np.pi, np.pi), None

    def _valid(self, obj: SceneObject, room: Room, placement: str, support: SceneObject | None) -> bool:
        corners = _footprint(obj)
        z0, z1 = _bottom_top(obj)
        for other in self.objects.values():
            if other is support:
                continue
            o0, o1 = _bottom_top(other)
            if o0 < z1 - 1e-6 and z0 < o1 - 1e-6 and convex_overlap(corners, _footprint(other)):
                return False
        if placement == "on":
            return True
        contour = _ccw(room).astype(np.float32)
        if any(cv2.pointPolygonTest(contour, (float(x), float(y)), False) < 0 for x, y in corners):
            return False
        if any(convex_overlap(corners, w) for w in self.walls):
            return False
        hung = placement == "wall" and z0 - room.floor_z > MOUNT_BOTTOM_M
        if any(convex_overlap(corners, zone) for zone in (self.mount_zones if hung else self.door_zones)):
            return False
        if z0 >= FLOOR_LEVEL_M:
            return True
        return self._door_groups((*self.objects.values(), obj)) <= self.door_groups

    # -- geometry of the current objects -------------------------------------------------------
    def _support(self, obj: SceneObject) -> SceneObject | None:
        """The object `obj` rests on, if any."""
        bottom = _bottom_top(obj)[0]
        for other in self.objects.values():
            if other.instance == obj.instance or abs(_bottom_top(other)[1] - bottom) > SUPPORT_TOL_M:
                continue
            contour = _footprint(other).astype(np.float32)
            if cv2.pointPolygonTest(contour, (float(obj.centre[0]), float(obj.centre[1])), False) >= 0:
                return other
        return None

    def _floor(self, room_id: int) -> float:
        """z of a room's floor (0 for objects in no room)."""
        return self.rooms[room_id].floor_z if room_id in self.rooms else 0.0

    def _can_carry(self, sup: SceneObject, size: np.ndarray) -> bool:
        cls = CLASSES.get(sup.label)
        return (
            cls is not None
            and cls.support
            and bool((np.asarray(sup.size[:2]) > np.abs(size[:2]) + 0.02).all())
        )

    def _against_wall(self, obj: SceneObject) -> bool:
        if _bottom_top(obj)[0] - self._floor(obj.room) > MOUNT_BOTTOM_M:
            return True
        grown = box_corners(np.asarray(obj.centre), np.asarray(obj.size[:2]) + 2 * WALL_GAP_M, obj.yaw)
        return any(convex_overlap(grown, w) for w in self.walls)

    def _door_groups(self, objects: tuple[SceneObject, ...]) -> int:
        """In how many separate pieces the robot's free space holds the doors (1: all connected)."""
        free = self.grid.free_space(self.layout.with_objects(objects), FLOOR_LEVEL_M)
        ok = self.grid.clearance(free) > ROBOT_RADIUS_M
        _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
        px = np.round(self.grid.to_px(np.asarray(self.doors).reshape(-1, 2))).astype(int)
        inside = (
            (px[:, 0] >= 0) & (px[:, 0] < labels.shape[1]) & (px[:, 1] >= 0) & (px[:, 1] < labels.shape[0])
        )
        ids = labels[px[inside, 1], px[inside, 0]]
        return len(set(ids[ids > 0].tolist())) + int((ids == 0).sum())


def _half_thickness_at(foot: np.ndarray, wall: Wall) -> float:
    """Half the wall's thickness if `foot` lies on its centreline, else 0."""
    a, b = np.asarray(wall.start), np.asarray(wall.end)
    t = float(np.dot(foot - a, b - a) / np.dot(b - a, b - a))
    on_line = 0 <= t <= 1 and float(np.linalg.norm(a + t * (b - a) - foot)) < 1e-4
    return wall.thickness / 2 if on_line else 0.0
