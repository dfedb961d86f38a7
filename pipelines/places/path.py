"""A robot path for view planning: steps at a fixed time interval with position (x, y) and heading.

`path.parquet` (docs/artifacts.md): `step`, `t` (s), `x`, `y` (m, world), `yaw` (rad, the heading the
pan angle is measured from). Any table with `timestamp` and `T_world_cam` (a scan's frames.parquet, a
synth gt/trajectory.parquet) is accepted too: it is resampled every `step_s`, and the heading is the
direction of travel (kept while the robot stands or turns in place).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.errors import BadInputError
from pipelines.io.parquet import read_table

_MOVE_M = 0.02  # shorter displacements keep the previous heading


@dataclass(frozen=True)
class RobotPath:
    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @property
    def step_s(self) -> float:
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1.0

    @property
    def distance(self) -> np.ndarray:
        """Distance travelled up to each step (m)."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.xy, axis=0), axis=1))])


def headings(xy: np.ndarray) -> np.ndarray:
    """Direction of travel at each point (rad): towards the next point at least _MOVE_M away, else the
    last one known."""
    yaw = np.zeros(len(xy))
    current = None
    for k in range(len(xy) - 1, -1, -1):  # backwards: each point looks ahead
        ahead = xy[k + 1 :] - xy[k]
        far = np.flatnonzero(np.linalg.norm(ahead, axis=1) >= _MOVE_M) if len(ahead) else []
        if len(far) and far[0] == 0:
            current = float(np.arctan2(ahead[0, 1], ahead[0, 0]))
        yaw[k] = np.nan if current is None else current
    # stands at the start: take the first heading; ahead of a stop: the last travel direction
    valid = np.flatnonzero(~np.isnan(yaw))
    if not len(valid):
        return np.zeros(len(xy))
    for k in range(len(xy)):
        if np.isnan(yaw[k]):
            prev = valid[valid < k]
            yaw[k] = yaw[prev[-1]] if len(prev) else yaw[valid[0]]
    return yaw


def resample(t: np.ndarray, xy: np.ndarray, step_s: float) -> RobotPath:
    """Positions every step_s (linear interpolation) with their travel headings."""
    grid = np.arange(t[0], t[-1] + 1e-9, step_s)
    pts = np.column_stack([np.interp(grid, t, xy[:, 0]), np.interp(grid, t, xy[:, 1])])
    return RobotPath(grid - grid[0], pts, headings(pts))


def load_path(path: str | Path, step_s: float) -> RobotPath:
    """A path table, or a poses table (timestamp, T_world_cam) resampled every step_s."""
    path = Path(path)
    table = read_table(path, unreadable="not a Parquet table")
    cols = set(table.column_names)
    if {"t", "x", "y", "yaw"} <= cols:
        t, x, y, yaw = (table[c].to_numpy().astype(np.float64) for c in ("t", "x", "y", "yaw"))
        out = RobotPath(t, np.column_stack([x, y]), yaw)
    elif {"timestamp", "T_world_cam"} <= cols:
        T = np.asarray(table["T_world_cam"].to_pylist(), np.float64).reshape(-1, 4, 4)
        t = table["timestamp"].to_numpy().astype(np.float64)
        if len(t) and (not np.all(np.isfinite(T)) or np.any(np.diff(t) <= 0)):
            raise BadInputError(path, "poses must be finite with increasing timestamps")
        out = resample(t, T[:, :2, 3], step_s) if len(t) else RobotPath(t, np.zeros((0, 2)), t)
    else:
        raise BadInputError(path, "expected columns t, x, y, yaw (or timestamp, T_world_cam)")
    if len(out) < 2:
        raise BadInputError(path, f"a path needs at least 2 steps, got {len(out)}")
    if not (np.all(np.isfinite(out.xy)) and np.all(np.isfinite(out.yaw)) and np.all(np.diff(out.t) > 0)):
        raise BadInputError(path, "steps must be finite with increasing t")
    return out


def without_stops(path: RobotPath, min_move_m: float) -> RobotPath:
    """The path driven without standing still: steps that moved less than min_move_m from the last kept
    one are dropped and the rest retimed at the same interval (the robot drives through the places
    instead of stopping to turn in place)."""
    keep, last = [0], path.xy[0]
    for k in range(1, len(path)):
        if np.linalg.norm(path.xy[k] - last) >= min_move_m:
            keep.append(k)
            last = path.xy[k]
    idx = np.array(keep)
    return RobotPath(np.arange(len(idx)) * path.step_s, path.xy[idx], path.yaw[idx])
