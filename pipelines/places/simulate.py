"""The simulation of `semmap places simulate` (judged by `semmap eval places`): pan cameras driven along
a synthetic scan's trajectory through its ground-truth layout, a simulated detector, online
categorization — one trace per policy.

What the simulation reads from the scan (gt/ files, by their documented format; nothing of
pipelines/synth is imported): the walls with their doors and passages and the rooms (gt/layout.json),
the objects (label, box), the true trajectory (gt/trajectory.parquet, resampled every `step_s`,
heading = direction of travel) and the label set (scan.json). What the methods get: the place polygons
and walls (as a floor plan would give them) and the detections.

The simulated detector (its own model, see SIM_CONFIG): an object is seen when its centre is within
the field of view (widened by half its angular width), within `camera_range_m` and not behind a wall;
it is detected with probability detect_max·σ((θ − θ50)/w) of its angular size θ. Each object keeps its
errors: a share of in-set objects is persistently mistaken for another label, out-of-set objects are
mostly `other`, else a persistent wrong label. Each detection's top mass is U(0.45, 0.95), the rest
half on `other` and half on three random labels. The mapped position has Gaussian error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.special import expit

from pipelines.core.angles import wrap_angle
from pipelines.core.categorical import entropy
from pipelines.core.geometry2d import segments_cross, subtract_intervals
from pipelines.errors import BadInputError
from pipelines.io.scan_reader import Scan
from pipelines.io.tables.gt import LAYOUT_JSON, PASSABLE_KINDS, TRAJECTORY
from pipelines.places.categorize import PlaceFilter, label_rows
from pipelines.places.geometry import Places
from pipelines.places.knowledge import knowledge_base
from pipelines.places.path import RobotPath, load_path, without_stops
from pipelines.places.schedule import run_schedule
from pipelines.places.viewmodel import ViewModel

DRIVE_MIN_MOVE_M = 0.05


@dataclass(frozen=True)
class World:
    """The ground truth the simulation drives: places (named by true category), walls, objects, path."""

    places: Places
    segments: np.ndarray
    labels: tuple[str, ...]
    object_label: tuple[str, ...]
    object_centre: np.ndarray  # (O, 2)
    object_size: np.ndarray  # (O, 3)
    path: RobotPath


def load_world(scan_dir: Path, step_s: float, stops: bool = True) -> World:
    """The simulation's world from a synthetic scan folder (`stops`: keep the trajectory's stands)."""
    scan = Scan.open(scan_dir)
    layout_path = LAYOUT_JSON.path(scan_dir)
    try:
        layout = json.loads(layout_path.read_text())
        segs = []
        for w in layout["walls"]:
            doors = [tuple(o["along"]) for o in w.get("openings", []) if o["kind"] in PASSABLE_KINDS]
            segs.append(subtract_intervals(np.asarray(w["start"], float), np.asarray(w["end"], float), doors))
        rooms = layout["rooms"]
        places = Places(
            tuple(int(r["id"]) for r in rooms),
            tuple(np.asarray(r["polygon"], np.float64) for r in rooms),
            tuple(str(r["category"]) for r in rooms),
        )
        objects = layout.get("objects", [])
        centre = np.array([o["centre"][:2] for o in objects], np.float64).reshape(-1, 2)
        size = np.array([o["size"] for o in objects], np.float64).reshape(-1, 3)
        labels = tuple(str(o["label"]) for o in objects)
    except FileNotFoundError:
        raise BadInputError(layout_path, "missing (the simulation needs a synthetic scan's gt/)") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(layout_path, f"not a semmap layout ({type(exc).__name__}: {exc})") from None
    if not len(places):
        raise BadInputError(layout_path, "no rooms")
    path = load_path(TRAJECTORY.path(scan_dir), step_s)
    if not stops:
        path = without_stops(path, DRIVE_MIN_MOVE_M)
    return World(places, np.concatenate(segs), tuple(scan.meta.labels), labels, centre, size, path)


class SimulatedDetector:
    """Detections of the world's objects from a camera at a path step and pan (module docstring)."""

    def __init__(self, world: World, config: dict, seed: int):
        self.world, self.config, self.seed = world, config, seed
        self.K = len(world.labels)
        index = {label: i for i, label in enumerate(world.labels)}
        rng = np.random.default_rng([seed, 1])
        self.shown = np.empty(len(world.object_label), np.int64)  # the label index each object shows
        for i, label in enumerate(world.object_label):
            true = index.get(label)
            if true is None:
                wrong = rng.random() > config["ood_other_rate"]
                self.shown[i] = int(rng.integers(self.K)) if wrong else self.K
            elif rng.random() < config["confusion_rate"]:
                self.shown[i] = int((true + rng.integers(1, self.K)) % self.K)
            else:
                self.shown[i] = true
        self.mapped_xy = world.object_centre + rng.normal(
            0, config["position_sigma_m"], world.object_centre.shape
        )
        self._sight = [self._in_sight(k) for k in range(len(world.path))]

    def _in_sight(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Objects in range and not behind a wall at step k: indices, bearings (world), half-widths, sizes."""
        w, c = self.world, self.config
        v = w.object_centre - w.path.xy[k]
        d = np.linalg.norm(v, axis=1)
        idx = np.flatnonzero((d >= c["min_range_m"]) & (d <= c["camera_range_m"]))
        origin = np.repeat(w.path.xy[k][None], len(idx), 0)
        idx = idx[~segments_cross(origin, w.object_centre[idx], w.segments)]
        half = np.arctan(np.max(w.object_size[idx, :2], axis=1) / 2 / d[idx])
        face = np.sqrt(np.max(w.object_size[idx, :2], axis=1) * w.object_size[idx, 2])
        size_deg = np.degrees(2 * np.arctan(face / 2 / d[idx]))
        return idx, np.arctan2(v[idx, 1], v[idx, 0]), half, size_deg

    def detect(self, k: int, pan: float) -> list[tuple[int, np.ndarray]]:
        """(object index, class distribution (K + 1)) of every detection at step k with pan `pan`."""
        c = self.config
        idx, bearing, half, size_deg = self._sight[k]
        rel = np.abs(wrap_angle(bearing - (self.world.path.yaw[k] + pan)))
        in_view = rel <= np.radians(c["fov_deg"]) / 2 + 0.5 * half
        p = c["detect_max"] * expit((size_deg - c["detect_size50_deg"]) / c["detect_size_width_deg"])
        rng = np.random.default_rng([self.seed, 2, k])
        hit = in_view & (rng.random(len(idx)) < p)
        out = []
        for i in idx[hit]:
            probs = np.zeros(self.K + 1)
            top = rng.uniform(0.45, 0.95)
            rest = 1.0 - top
            probs[self.K] += rest / 2
            probs[rng.integers(0, self.K, 3)] += rest / 6
            probs[self.shown[i]] += top
            out.append((int(i), probs))
        return out


def simulate(world: World, config: dict, policy: str, kb_name: str | None = None) -> dict[str, np.ndarray]:
    """The trace of one policy: per step t, distance, the robot's place (index, −1 outside), its true and
    predicted category (−1: no evidence yet), every place's prediction (`pred_all`, (n, P)) and true
    category (`place_true`, (P,)), the posterior's entropy, the pan and the place's gain."""
    kb = knowledge_base(kb_name or config["kb"], tuple(config["categories"]), config["kb_temperature"])
    rows = label_rows(kb, world.labels)
    filt = PlaceFilter(rows, len(world.places), config["unusual_object_rate"])
    detector = SimulatedDetector(world, config, int(config["seed"]))
    model = ViewModel(world.places, world.segments, world.path.xy, world.path.yaw, config)
    categories = list(config["categories"])
    place_of_object = world.places.locate(detector.mapped_xy)
    n = len(world.path)
    pred, ent = np.full(n, -1), np.zeros(n)
    pred_all = np.full((n, len(world.places)), -1)

    def on_view(k: int, pan: float) -> None:
        for i, probs in detector.detect(k, pan):
            if place_of_object[i] >= 0:
                filt.observe(int(place_of_object[i]), i, probs)
        belief = filt.belief()
        pred_all[k] = np.where(belief.max(axis=1) > 1.0 / belief.shape[1] + 1e-9, belief.argmax(axis=1), -1)
        here = model.step_place[k]
        if here >= 0:
            b = belief[here]
            ent[k] = float(entropy(b))
            pred[k] = pred_all[k, here]

    pans, gains = run_schedule(policy, model, config, world.path.step_s, rows[:-1], filt.belief, on_view)
    truth = np.array([categories.index(nm) if nm in categories else -2 for nm in world.places.names])
    here = model.step_place
    return {
        "t": world.path.t,
        "distance": world.path.distance,
        "place": here,
        "true": np.where(here >= 0, truth[here], -1),
        "pred": pred,
        "pred_all": pred_all,
        "place_true": truth,
        "entropy": ent,
        "pan": pans,
        "gain": gains,
    }
