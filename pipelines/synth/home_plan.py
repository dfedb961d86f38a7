"""The floor plan of a large home (building = "home-large"): rooms composed from zones.

The footprint (x from 0, y from 0: the world origin at its south-west corner) holds three bands:
south (garage, kitchen, dining room, living room, west to east), a corridor along x, and north
(a bathroom and three bedrooms in random order). West of the corridor and north of the garage lie
the laundry and a second bathroom or an office. Closets are carved from the north-west corners of
bedrooms and a pantry from the kitchen's corner against the garage; they are too narrow for the
robot (inner width below 0.45 m). The garage's floor is a step lower. A three-sided bay replaces a
stretch of the living room's facade, its sides at free angles. With probability
`free_angle_fraction` each: the east facade is turned to a free angle, the dining/living partition
too, and the east-most north room gets a second bay. With `corridor`, the corridor is a T whose
stem reaches the front facade (the entrance) and the garage juts out south (an L footprint).
Boundaries are shared lines evaluated once per vertex, so neighbouring polygons coincide exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

CLOSET_INNER_WIDTH = 0.44  # most inner width of a closet or pantry (m): below the robot's 2 × 0.25 m
_CLOSET_AREA = (0.5, 1.4)  # m²
_LINE = tuple[float, float]  # a boundary x = x0 + k·y


@dataclass
class PlanRoom:
    """One room of the plan; closets and pantries name the room their door opens into (`host`)."""

    category: str
    polygon: np.ndarray  # (N, 2), counter-clockwise
    floor_z: float = 0.0
    host: int | None = None


@dataclass
class Plan:
    """Rooms (the corridor first) and the openings the walls must carry, as segments on room edges."""

    rooms: list[PlanRoom]
    exterior_thickness: float
    bays: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # each gets a window
    passages: list[tuple[int, int]] = field(default_factory=list)  # room pairs joined door-less
    garage_door: tuple[np.ndarray, np.ndarray] | None = None  # exterior segment of the wide door
    entrance: tuple[np.ndarray, np.ndarray] | None = None  # exterior segment of the front door


def _x(line: _LINE, y: float) -> float:
    return line[0] + line[1] * y


def _quad(left: _LINE, right: _LINE, y0: float, y1: float) -> list[tuple[float, float]]:
    return [(_x(left, y0), y0), (_x(right, y0), y0), (_x(right, y1), y1), (_x(left, y1), y1)]


def _vertical(x: float) -> _LINE:
    return (x, 0.0)


def _slanted(x_mid: float, y_mid: float, angle: float) -> _LINE:
    """The line through (x_mid, y_mid) turned by `angle` from the y axis."""
    k = math.tan(angle)
    return (x_mid - k * y_mid, k)


def _bay(p: tuple, q: tuple, rng: np.random.Generator) -> list[tuple[float, float]]:
    """Four points replacing the middle of facade edge p→q (counter-clockwise room): a three-sided
    bay bulging outwards, its sides at 30–58° to the facade (interior angles 122–150°)."""
    a, b = np.asarray(p, float), np.asarray(q, float)
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length
    out = np.array([u[1], -u[0]])  # right of the edge: outside a counter-clockwise room
    width = rng.uniform(min(2.4, length - 1.0), min(3.2, length - 1.0))
    depth = rng.uniform(0.6, 0.9)
    steepest = max(math.radians(30), math.atan2(depth, (width - 1.0) / 2))  # the front stays ≥ 1 m
    side = depth / math.tan(rng.uniform(steepest, math.radians(58)))
    s0 = rng.uniform(0.5, length - 0.5 - width)
    pts = [a + u * s0, a + u * (s0 + side) + out * depth, a + u * (s0 + width - side) + out * depth]
    return [tuple(v) for v in [*pts, a + u * (s0 + width)]]


def _closet_depth(back_thickness: float, config: dict) -> float:
    """Centreline depth of a closet whose inner width stays ≤ CLOSET_INNER_WIDTH with any wall."""
    return CLOSET_INNER_WIDTH + back_thickness / 2 + config["interior_thickness"][0] / 2


def _closet_length(depth: float, room_width: float, rng: np.random.Generator) -> float:
    """Length of a closet along its door wall: room for a door and two jambs, area within range."""
    hi = min(2.2, _CLOSET_AREA[1] / depth - 0.05, room_width - 1.2)
    lo = max(1.25, _CLOSET_AREA[0] / depth + 0.05)
    return float(rng.uniform(lo, max(lo, hi)))


def compose_plan(config: dict, rng: np.random.Generator) -> Plan:
    """Rooms and required openings of one large home (see the module docstring)."""
    free, tee = config["free_angle_fraction"], bool(config["corridor"])
    t_ext = float(rng.uniform(*config["exterior_thickness"]))
    ds, cw, dn = rng.uniform(4.2, 5.0), rng.uniform(1.2, 1.45), rng.uniform(3.4, 4.0)
    yc0, yc1 = ds, ds + cw
    depth = yc1 + dn
    gw = rng.uniform(4.3, 5.4)
    front = rng.uniform(0.8, min(1.5, 35.0 / gw - ds)) if tee else 0.0  # garage juts out south
    kw, dw, lw = rng.uniform(3.6, 4.4), rng.uniform(3.0, 3.8), rng.uniform(4.6, 5.4)
    xk = gw + kw
    xs = (xk, xk + cw) if tee else None
    xd = xk + (cw if tee else 0.0)
    width = xd + dw + lw
    east = _vertical(width)
    if rng.random() < free:  # east facade at a free angle, wider at the south (the living room's bay)
        east = _slanted(width, depth / 2, -rng.uniform(math.radians(6), math.radians(14)))
    part = _vertical(xd + dw)
    if rng.random() < free:  # dining/living partition at a free angle, the living room wider south
        part = _slanted(xd + dw, ds / 2, rng.uniform(math.radians(8), math.radians(18)))

    rooms: list[PlanRoom] = []

    def add(category: str, pts: list, **kw: object) -> int:
        rooms.append(PlanRoom(category, np.round(np.asarray(pts, float), 4), **kw))  # type: ignore[arg-type]
        return len(rooms) - 1

    gx = _vertical(gw)
    if xs:  # T: the stem from the front facade up to the corridor strip
        corridor = [(xs[0], 0.0), (xs[1], 0.0), (xs[1], yc0), *_quad(gx, east, yc0, yc1)[1:3]]
        corridor += [(gw, yc1), (gw, yc0), (xs[0], yc0)]
    else:
        corridor = _quad(gx, east, yc0, yc1)
    i_corr = add("corridor", corridor)
    living = _quad(part, east, 0.0, ds)
    i_living = add("living room", [living[0], *_bay(living[0], living[1], rng), *living[1:]])
    i_dining = add("dining room", _quad(_vertical(xd), part, 0.0, ds))
    bays = _pairs(rooms[i_living].polygon[1:5])

    kitchen = _quad(gx, _vertical(xk), 0.0, ds)
    closets: list[tuple[str, list, int]] = []
    if rng.random() < 0.8:  # pantry in the kitchen's corner by the garage, its door to the east
        d = _closet_depth(config["interior_thickness"][0], config)
        a = _closet_length(d, ds, rng)
        kitchen = [kitchen[0], kitchen[1], kitchen[2], (gw + d, ds), (gw + d, ds - a), (gw, ds - a)]
        closets.append(("pantry", _quad(gx, _vertical(gw + d), ds - a, ds), len(rooms)))
    add("kitchen", kitchen)
    garage = add(
        "garage", _quad(_vertical(0.0), gx, -front, ds), floor_z=-round(float(rng.uniform(0.1, 0.2)), 4)
    )
    lh = rng.uniform(cw + 0.6, cw + 1.2)
    add("laundry", _quad(_vertical(0.0), gx, ds, ds + lh))
    add(str(rng.choice(["bathroom", "office"])), _quad(_vertical(0.0), gx, ds + lh, depth))

    north = [str(c) for c in rng.permutation(["bedroom", "bedroom", "bedroom", "bathroom"])]
    narrowest = min(_x(east, yc1), _x(east, depth)) - gw
    shares = np.array([rng.uniform(2.0, 2.5) if c == "bathroom" else 0.0 for c in north])
    beds = shares == 0
    weights = rng.uniform(0.85, 1.15, beds.sum())
    shares[beds] = (narrowest - shares.sum()) * weights / weights.sum()
    xs_north = gw + np.concatenate([[0.0], np.cumsum(shares)])
    d_bed = _closet_depth(t_ext, config)
    closet_odds = rng.random(len(north))
    if sum(closet_odds[beds] < 0.8) + len(closets) < 2:  # 2 closets at least: the first bedrooms get them
        closet_odds[np.flatnonzero(beds)[: 2 - len(closets)]] = 0.0
    for k, category in enumerate(north):
        left = _vertical(float(xs_north[k]))
        right = east if k == len(north) - 1 else _vertical(float(xs_north[k + 1]))
        pts = _quad(left, right, yc1, depth)
        if category == "bedroom" and closet_odds[k] < 0.8:
            x0 = float(xs_north[k])
            a = _closet_length(d_bed, min(_x(right, yc1), _x(right, depth)) - x0, rng)
            pts = [*pts[:3], (x0 + a, depth), (x0 + a, depth - d_bed), (x0, depth - d_bed)]
            closets.append(("closet", _quad(left, _vertical(x0 + a), depth - d_bed, depth), len(rooms)))
        if k == len(north) - 1 and rng.random() < free:  # a second bay on the turned east facade
            bay = _bay(pts[1], pts[2], rng)
            bays += _pairs(np.round(bay, 4))
            pts = [pts[0], pts[1], *bay, *pts[2:]]
        add(category, pts)
    for category, pts, host in closets:
        add(category, pts, host=host)
    g = rooms[garage].polygon
    entrance = (
        (rooms[i_corr].polygon[0], rooms[i_corr].polygon[1]) if xs else tuple(rooms[i_corr].polygon[1:3])
    )
    return Plan(rooms, t_ext, bays, [(i_living, i_dining)], (g[0], g[1]), entrance)  # type: ignore[arg-type]


def _pairs(pts: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Consecutive point pairs of an open polyline."""
    return [(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
