"""What a pan camera would see along a robot path: the planner's world model.

The floor of every place is cut into square cells. From each path step, a cell is in sight when the
segment from the robot to it crosses no wall (door openings are gaps) and it lies between
`min_range_m` and `max_range_m`; its detection quality q(d) = q_max·σ((d_half − d)/d_width) is the chance
that an object there, in the field of view, is detected (it falls with distance as objects shrink in
the image). Each cell keeps s, the chance that its objects have already been seen: looking at it
updates s ← 1 − (1 − s)(1 − q). The expected number of still unseen objects a view reveals in a cell is
ρ·A·(1 − s)·q (ρ objects per m², A the cell area); the planner weighs it by the information an object
brings about the cell's place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.special import expit

from pipelines.core.angles import wrap_angle
from pipelines.core.geometry2d import segments_cross
from pipelines.places.geometry import Places

BEARING_BIN_DEG = 5.0


@dataclass
class StepView:
    """The cells in sight from one path step: their indices, quality q and bearing bin (robot frame)."""

    cells: np.ndarray
    quality: np.ndarray
    bearing_bin: np.ndarray


def floor_cells(places: Places, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (M, 2) on a cell_m grid inside the places and the place index of each."""
    lo = np.min([p.min(0) for p in places.polygons], axis=0)
    hi = np.max([p.max(0) for p in places.polygons], axis=0)
    xs = np.arange(lo[0] + cell_m / 2, hi[0], cell_m)
    ys = np.arange(lo[1] + cell_m / 2, hi[1], cell_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    place = places.locate(grid)
    return grid[place >= 0], place[place >= 0]


class ViewModel:
    """Cells, their places and what each path step sees of them; `seen` is the running coverage s."""

    def __init__(
        self, places: Places, segments: np.ndarray, xy: np.ndarray, heading: np.ndarray, config: dict
    ):
        self.config = config
        self.places = places
        self.cells, self.cell_place = floor_cells(places, config["cell_m"])
        self.cell_area = config["cell_m"] ** 2
        self.seen = np.zeros(len(self.cells))
        self.xy, self.heading = np.asarray(xy, np.float64), np.asarray(heading, np.float64)
        self.step_place = places.locate(self.xy)
        self.n_bins = round(360.0 / BEARING_BIN_DEG)
        self.steps = [self._step_view(k, segments) for k in range(len(self.xy))]

    def _step_view(self, k: int, segments: np.ndarray) -> StepView:
        c = self.config
        d = np.linalg.norm(self.cells - self.xy[k], axis=1)
        near = np.flatnonzero((d >= c["min_range_m"]) & (d <= c["max_range_m"]))
        if len(segments):
            # only walls that can lie between the robot and a cell in range matter
            box = shapely.box(*(self.xy[k] - c["max_range_m"]), *(self.xy[k] + c["max_range_m"]))
            keep = shapely.intersects(shapely.linestrings(segments), box)
            near = near[
                ~segments_cross(np.repeat(self.xy[k][None], len(near), 0), self.cells[near], segments[keep])
            ]
        v = self.cells[near] - self.xy[k]
        bearing = wrap_angle(np.arctan2(v[:, 1], v[:, 0]) - self.heading[k])
        b = np.floor((bearing + np.pi) / np.radians(BEARING_BIN_DEG)).astype(np.int64) % self.n_bins
        q = c["quality_max"] * expit((c["quality_half_m"] - d[near]) / c["quality_width_m"])
        return StepView(near, q, b)

    def bin_weights(self, k: int, gain: np.ndarray, place_only: bool) -> np.ndarray:
        """(n_bins,) expected information per bearing bin at step k: Σ gain[place]·ρA(1 − s)q over the cells
        in sight (only those of the place the robot is in at step k when `place_only`)."""
        sv = self.steps[k]
        w = gain[self.cell_place[sv.cells]] * (1.0 - self.seen[sv.cells]) * sv.quality
        w = w * self.config["object_density_m2"] * self.cell_area
        if place_only:
            w = w * (self.cell_place[sv.cells] == self.step_place[k])
        return np.bincount(sv.bearing_bin, weights=w, minlength=self.n_bins)

    def look(self, k: int, pan: float) -> None:
        """Update the coverage s with the view of step k at pan angle `pan` (rad, robot frame)."""
        sv = self.steps[k]
        centre = -np.pi + (sv.bearing_bin + 0.5) * np.radians(BEARING_BIN_DEG)
        inside = np.abs(wrap_angle(centre - pan)) <= np.radians(self.config["fov_deg"]) / 2
        idx = sv.cells[inside]
        self.seen[idx] = 1.0 - (1.0 - self.seen[idx]) * (1.0 - sv.quality[inside])
