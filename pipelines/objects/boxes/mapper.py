"""The boxes backend's state and frame step: observe → associate → fuse or start → non-detections →
duplicate merging every `merge_every` frames. Only the map is kept, never the frames.

A second session starts from the first one's objects.parquet (`from_map_object` rebuilds each
object's evidence from its row: faces from the observed corners, weights and class mass from its
detection count, existence from its score, but at most 1 − `change_prior`: between visits objects
move, so a carried object must be seen again to be as certain as before); its removed objects stay
in the table as they were.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from dataclasses import fields

import numpy as np

from pipelines.core.categorical import bhattacharyya_coefficient
from pipelines.io.frames import tick
from pipelines.io.tables.objects import ACTIVE, REMOVED
from pipelines.objects.boxes.association import associate
from pipelines.objects.boxes.faces import faces_from_corners
from pipelines.objects.boxes.fusion import BoxObject, fuse_observation, missed, new_object
from pipelines.objects.boxes.merging import merge_duplicates
from pipelines.objects.boxes.nondetection import expected, seen_by_any
from pipelines.objects.boxes.observation import Observation, observe
from pipelines.objects.floor import FloorEstimate, sampled
from pipelines.objects.inputs import FrameDetections, FrameView
from pipelines.objects.model import MapObject

_RELOAD_FACE_WEIGHT = 0.5  # weight per past detection of a reloaded object's faces (a typical observation's)


def from_map_object(m: MapObject, config: dict) -> BoxObject:
    """A stored map object with its evidence rebuilt (module docstring)."""
    obj = BoxObject(**{f.name: getattr(m, f.name) for f in fields(MapObject)})
    obj.face_observed = faces_from_corners(m.corners_observed, min_corners=1)
    obj.face_weight = np.full(6, min(m.observations * _RELOAD_FACE_WEIGHT, config["weight_cap"]))
    obj.yaw_weight = min(m.observations * _RELOAD_FACE_WEIGHT, config["yaw_weight_cap"])
    obj.position_weight = min(m.observations * _RELOAD_FACE_WEIGHT, config["weight_cap"])
    obj.class_mass = config["dirichlet_prior"] + m.observations
    p = float(np.clip(min(m.score, 1.0 - config["change_prior"]), 1e-6, 1 - 1e-6))
    obj.logodds = float(np.log(p / (1 - p)))  # objects move between visits: at most 1 − change_prior
    return obj


class BoxMapper:
    """The LTC-Mapping object map being built (module docstring)."""

    def __init__(self, config: dict, session: int = 1, previous: list[MapObject] = ()):
        self.config = config
        self.session = session
        self.objects: dict[int, BoxObject] = {}
        self.kept: list[MapObject] = []  # earlier sessions' removed objects, written back unchanged
        for m in previous:
            if m.status == ACTIVE:
                self.objects[m.instance] = from_map_object(m, config)
            else:
                self.kept.append(m)
        self.previous = {m.instance for m in previous}
        self.next_id = max((m.instance for m in previous), default=0) + 1
        self.links: list[tuple[int, int, int]] = []  # (frame, det, instance) of every fused detection
        self.counts: Counter[str] = Counter()
        self.timings: dict[str, float] = defaultdict(float)
        self.frames = 0
        self.floor = FloorEstimate()
        self._floor_rays: np.ndarray | None = None

    def step(self, frame: int, view: FrameView, dets: FrameDetections) -> None:
        """Update the map with one frame's detections."""
        cfg = self.config
        t = time.perf_counter()
        if self._floor_rays is None:
            self._floor_rays = sampled(view.camera.rays()).reshape(-1, 3)
        self.floor.add(view.depth, view.T_world_cam, self._floor_rays)
        floor = self.floor.height
        observations: list[Observation] = []
        for r in np.flatnonzero(dets.score >= cfg["score_min"]):
            obs = observe(
                view, int(r), dets.box[r], dets.masks[r], dets.probs[r], float(dets.score[r]), floor, cfg
            )
            self.counts["observations" if obs is not None else "dropped_detections"] += 1
            if obs is not None:
                observations.append(obs)
        t = tick(self.timings, "observe", t)
        active = [o for o in self.objects.values() if o.active]
        pairs = associate(observations, active, cfg)
        t = tick(self.timings, "associate", t)
        matched = np.zeros(len(active), bool)
        used = set()
        for i, j in pairs:
            fuse_observation(active[j], observations[i], frame, self.session, cfg)
            matched[j] = True
            used.add(i)
            self.links.append((frame, int(dets.det[observations[i].row]), active[j].instance))
        for i, obs in enumerate(observations):
            if i not in used:
                obj = new_object(self.next_id, obs, frame, self.session, cfg)
                self.objects[obj.instance] = obj
                self.links.append((frame, int(dets.det[obs.row]), obj.instance))
                self.next_id += 1
                self.counts["started"] += 1
        self.counts["matched"] += len(pairs)
        t = tick(self.timings, "fuse", t)
        if cfg["nondetection"] and active:
            self._nondetections(active, matched, view, dets)
        t = tick(self.timings, "nondetection", t)
        self.frames += 1
        if cfg["merge"] and self.frames % cfg["merge_every"] == 0:
            self.counts["merged"] += merge_duplicates(self.objects, cfg)
        tick(self.timings, "merge", t)

    def _nondetections(
        self, active: list[BoxObject], matched: np.ndarray, view: FrameView, dets: FrameDetections
    ) -> None:
        exp, rects = expected(active, view, self.config)
        compatible = None
        if self.config["seen_class_min"] > 0 and len(dets.probs):
            objects_probs = np.array([o.probs for o in active])
            compatible = bhattacharyya_coefficient(objects_probs, dets.probs) >= self.config["seen_class_min"]
        seen = seen_by_any(rects, dets.box.astype(np.float64), self.config["seen_iou"], compatible)
        for j in np.flatnonzero(exp & ~matched & ~seen):
            obj = active[j]
            missed(obj, self.session, self.config, carried=obj.instance in self.previous)
            self.counts["nondetections"] += 1
            if obj.score < self.config["remove_below"]:
                obj.status = REMOVED
                self.counts["removed"] += 1

    def finish(self) -> list[MapObject]:
        """The final map: a last merging pass; unconfirmed new objects (fewer than `min_observations`
        detections) are dropped; earlier sessions' objects are always kept."""
        t = time.perf_counter()
        if self.config["merge"]:
            self.counts["merged"] += merge_duplicates(self.objects, self.config)
        tick(self.timings, "merge", t)
        out: list[MapObject] = list(self.kept)
        for obj in self.objects.values():
            if obj.instance in self.previous or obj.observations >= self.config["min_observations"]:
                obj.sync()
                out.append(obj)
        return sorted(out, key=lambda o: o.instance)

    def resolved_links(self, written: set[int]) -> list[tuple[int, int, int]]:
        """The (frame, det, instance) links with merged instances redirected to the one that absorbed
        them, restricted to written objects."""
        redirect = {g: o.instance for o in self.objects.values() for g in o.merged}
        out = [(f, d, redirect.get(i, i)) for f, d, i in self.links]
        return [link for link in out if link[2] in written]
