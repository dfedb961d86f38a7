"""A 2D raster of a layout's floor (x, y): free space to place objects in and to plan the robot's path."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.synth.layout import PASSABLE_KINDS, Layout, Room, Wall

_SHIFT = 4  # cv2.fillPoly sub-pixel bits
MAX_STEP_M = 0.02  # the robot cannot climb a floor step higher than this


def robot_floor(layout: Layout) -> float:
    """z of the floor the robot drives on: the first room's."""
    return layout.rooms[0].floor_z


def on_robot_floor(layout: Layout, room: Room) -> bool:
    """Whether the robot can enter the room: its floor is within MAX_STEP_M of the robot's floor."""
    return abs(room.floor_z - robot_floor(layout)) <= MAX_STEP_M


def box_corners(centre: np.ndarray, size: np.ndarray, yaw: float) -> np.ndarray:
    """(4, 2) corners, counter-clockwise, of a rectangle of size (sx, sy) rotated by yaw about its centre."""
    c, s = np.cos(yaw), np.sin(yaw)  # synth's own on purpose: pipelines/synth/__init__.py
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.asarray(size[:2]) / 2
    return np.asarray(centre[:2]) + half @ np.array([[c, s], [-s, c]])


def wall_pieces_2d(wall: Wall, kinds: tuple[str, ...] = PASSABLE_KINDS) -> list[np.ndarray]:
    """Footprint rectangles (4, 2) of a wall without the spans of its openings of the given kinds."""
    cuts = sorted(o.along for o in wall.openings if o.kind in kinds)
    edges = [0.0, *[v for span in cuts for v in span], wall.length]
    a = np.asarray(wall.start)
    u = (np.asarray(wall.end) - a) / wall.length
    out = []
    for s0, s1 in zip(edges[::2], edges[1::2], strict=True):
        if s1 - s0 > 1e-6:
            out.append(box_corners(a + u * (s0 + s1) / 2, np.array([s1 - s0, wall.thickness]), wall.azimuth))
    return out


@dataclass(frozen=True)
class Grid:
    """Pixel (row, col) ↔ world (x, y): col = (x − x0) / res, row = (y − y0) / res."""

    origin: tuple[float, float]
    res: float
    shape: tuple[int, int]

    @classmethod
    def around(cls, layout: Layout, res: float, margin: float = 0.5) -> Grid:
        pts = np.concatenate([np.asarray(r.polygon) for r in layout.rooms])
        lo = pts.min(axis=0) - margin
        hi = pts.max(axis=0) + margin
        w, h = np.ceil((hi - lo) / res).astype(int) + 1
        return cls((float(lo[0]), float(lo[1])), res, (int(h), int(w)))

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world x, y → (..., 2) float pixel coordinates (col, row)."""
        return (np.asarray(xy) - self.origin) / self.res

    def to_world(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(N, 2) world x, y of pixel centres."""
        return np.stack([cols, rows], axis=-1) * self.res + self.origin

    def fill(self, mask: np.ndarray, polygon: np.ndarray, value: int) -> np.ndarray:
        """Rasterize a polygon (N, 2) into mask (in place, sub-pixel accurate); returns mask."""
        pts = np.round(self.to_px(polygon) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(mask, [pts], int(value), lineType=cv2.LINE_8, shift=_SHIFT)
        return mask

    def polygon_mask(self, polygon: np.ndarray) -> np.ndarray:
        return self.fill(np.zeros(self.shape, np.uint8), polygon, 1).astype(bool)

    def free_space(self, layout: Layout, max_object_bottom: float = 1.0) -> np.ndarray:
        """True where the floor is inside a room on the robot's floor level (on_robot_floor) and not under
        a wall (doors and passages are passable) or an object."""
        free = np.zeros(self.shape, np.uint8)
        for room in layout.rooms:
            self.fill(free, np.asarray(room.polygon), 1)
        for room in layout.rooms:  # after all rooms: a step's edge belongs to no free room
            if not on_robot_floor(layout, room):
                self.fill(free, np.asarray(room.polygon), 0)
        for wall in layout.walls:
            for piece in wall_pieces_2d(wall):
                self.fill(free, piece, 0)
        for obj in layout.objects:
            if obj.centre[2] - obj.size[2] / 2 < max_object_bottom:
                self.fill(free, box_corners(np.asarray(obj.centre), np.asarray(obj.size), obj.yaw), 0)
        return free.astype(bool)

    def clearance(self, free: np.ndarray) -> np.ndarray:
        """Distance (m) from each free pixel to the nearest blocked one."""
        return cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5) * self.res
