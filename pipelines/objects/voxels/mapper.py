"""The voxels backend's state and frame step (Voxeland): integrate the view's depth (hits, free space)
→ per mask: clean its points, associate by cell overlap, add its instance evidence to the voxels and
its class scores to the instance → background evidence for the rest of the view → merging every
`merge_every` frames. finish() prunes, disambiguates the semantically uncertain instances and turns
the evidence into map objects (boxes fitted to each instance's voxels) and the extra artifacts.
"""

from __future__ import annotations

import time
from collections import Counter

import cv2
import numpy as np

from pipelines.core.voxel_hash import neighbours, unpack, voxel_centres
from pipelines.errors import ConfigError
from pipelines.io.scan_reader import Scan
from pipelines.objects.floor import FloorEstimate, sampled
from pipelines.objects.inputs import FrameDetections, FrameView
from pipelines.objects.model import MapObject
from pipelines.objects.voxels.disambiguate import Crop, make_disambiguator
from pipelines.objects.voxels.evidence import category_opinion
from pipelines.objects.voxels.grid import NONE, VoxelGrid
from pipelines.objects.voxels.instances import Instance, View, absorb, associate, coarse_cells, merge_pairs
from pipelines.objects.voxels.points import ViewPoints, auto_stride, clean_mask, free_samples, view_points
from pipelines.objects.voxels.summary import VoxelMap, summarize


def fit_box(centres: np.ndarray, voxel: float, trim: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Gravity-aligned (centre, size, yaw) of the voxels: minimum-area rectangle of the footprint of
    those within the [trim, 1 − trim] height quantiles and xy distance quantiles from the median (stray
    voxels), z between the height quantiles."""
    zmin, zmax = np.quantile(centres[:, 2], [trim, 1.0 - trim])
    d = np.linalg.norm(centres[:, :2] - np.median(centres[:, :2], axis=0), axis=1)
    keep = d <= np.quantile(d, 1.0 - trim)
    (cx, cy), (w, h), angle = cv2.minAreaRect(centres[keep, :2].astype(np.float32))
    size = np.array([w + voxel, h + voxel, zmax - zmin + voxel])
    return np.array([cx, cy, 0.5 * (zmin + zmax)]), size, float(np.radians(angle))


class VoxelMapper:
    """Map state of one session (the Mapper protocol of pipelines/objects/backends.py)."""

    def __init__(self, config: dict, session: int, previous: list[MapObject], scan: Scan) -> None:
        if previous:
            raise ConfigError("--map", "the voxels backend builds one session's map (no --map update yet)")
        self.config, self.session, self.scan = config, session, scan
        self.voxel = float(config["voxel_size_m"])
        self.grid = VoxelGrid(self.voxel, config["voxel_slots"], hard=config["instance_evidence"] == "hard")
        self.disambiguator = make_disambiguator(config)  # checks the URL before the first frame
        self.instances: list[Instance] = []
        self.links: list[tuple[int, int, int]] = []
        self.redirect: dict[int, int] = {}  # merged instance → the one that absorbed it
        self._last_id = 0
        self.index_of = {int(f): i for i, f in enumerate(scan.frame_ids)}
        self.stride = auto_stride(scan.camera, self.voxel, config["pixel_stride"])
        self.frames = 0
        self.counts: dict[str, int] = Counter()
        self.timings: dict[str, float] = dict.fromkeys(
            ("integrate", "free_space", "masks", "background_merge", "finish", "disambiguate"), 0.0
        )
        self.map: VoxelMap | None = None
        self.floor = FloorEstimate()
        self.floor_rays = sampled(scan.camera.rays()).reshape(-1, 3)

    def integrate(self, view: FrameView) -> tuple[ViewPoints, np.ndarray]:
        """The view's depth into the map (hits, then free space along its rays): its grid points and
        the slots of the voxels it saw."""
        c = self.config
        t0 = time.perf_counter()
        self.floor.add(view.depth, view.T_world_cam, self.floor_rays)
        near, far = c["min_depth_m"], c["max_depth_m"]
        pts = view_points(view.depth, view.T_world_cam, view.camera, self.stride, self.voxel, near, far)
        surface = self.grid.observe(np.unique(pts.codes))
        t1 = time.perf_counter()
        self.timings["integrate"] += t1 - t0
        if c["free_space"]:
            free = free_samples(
                pts,
                view.T_world_cam,
                c["free_stride"],
                self.voxel,
                c["free_margin_voxels"],
                c["free_space_max_m"],
            )
            self.counts["free_updates"] += self.grid.free(free, surface)
        self.timings["free_space"] += time.perf_counter() - t1
        return pts, surface

    def step(self, frame: int, view: FrameView, dets: FrameDetections) -> None:
        c = self.config
        pts, surface = self.integrate(view)
        t2 = time.perf_counter()
        covered = [np.zeros(0, np.int64)]
        for r in range(len(dets.det)):
            if dets.masks[r] is not None:
                covered.append(self._observe_mask(frame, pts, dets, r))
        t3 = time.perf_counter()
        self.timings["masks"] += t3 - t2
        outside = np.setdiff1d(surface, np.concatenate(covered))
        self.grid.add_background(outside, c["background_evidence"])
        self.frames += 1
        if self.frames % c["merge_every"] == 0:
            self._merge()
        self.timings["background_merge"] += time.perf_counter() - t3

    def _observe_mask(self, frame: int, pts: ViewPoints, dets: FrameDetections, r: int) -> np.ndarray:
        """Detection r's mask into the map; the slots it covered (none when too small once cleaned)."""
        c = self.config
        floor = self.floor.height
        above = -np.inf if floor is None else floor + c["floor_margin_m"]
        codes = clean_mask(
            pts, dets.masks[r], self.voxel, c["dbscan_eps_voxels"], c["dbscan_min_points"], above
        )
        if len(codes) < c["min_mask_voxels"]:
            self.counts["masks_too_small"] += 1
            return np.zeros(0, np.int64)
        slots = self.grid.index.lookup(codes)
        cells = coarse_cells(codes, c["cell_voxels"])
        at = associate(
            cells, dets.probs[r], self.instances, c["assoc_iou"], c["assoc_inside"], c["assoc_class_min"]
        )

        if at < 0:
            k1 = dets.probs.shape[1]
            self._last_id += 1
            inst = Instance(self._last_id, cells, np.zeros(k1), first_seen=frame)
            self.instances.append(inst)
            self.counts["instances_started"] += 1
        else:
            inst = self.instances[at]
            inst.cells = np.union1d(inst.cells, cells)
        self.grid.vote(slots, inst.id, c["mask_evidence"])
        if c["neighbour_evidence"] > 0:
            near = self.grid.index.lookup(np.setdiff1d(neighbours(codes), codes))
            self.grid.vote(near[near >= 0], inst.id, c["neighbour_evidence"] * c["mask_evidence"])
        if c["semantic_fusion"] == "majority":
            inst.evidence[int(np.argmax(dets.probs[r]))] += 1.0
        else:
            inst.evidence += dets.probs[r]
        inst.observations += 1
        inst.last_seen = frame
        inst.add_view(
            View(self.index_of[frame], dets.box[r], float(dets.score[r]) * len(codes)), c["vlm_crops"]
        )
        self.links.append((frame, int(dets.det[r]), inst.id))
        self.counts["observations"] += 1
        return slots

    def _merge(self) -> None:
        pairs = merge_pairs(self.instances, self.config["merge_overlap"], self.config["merge_class_min"])
        if not pairs:
            return
        mapping = {}
        for keep, gone in pairs:
            absorb(self.instances[keep], self.instances[gone], self.config["vlm_crops"])
            mapping[self.instances[gone].id] = self.instances[keep].id
        self.grid.relabel(mapping)
        self.redirect.update(mapping)
        gone_ids = set(mapping)
        self.instances = [o for o in self.instances if o.id not in gone_ids]
        self.counts["merged"] += len(pairs)

    def finish(self) -> list[MapObject]:
        t0 = time.perf_counter()
        self._merge()
        few = [o for o in self.instances if o.observations < self.config["min_observations"]]
        self.grid.relabel({o.id: NONE for o in few})
        self.instances = [o for o in self.instances if o.observations >= self.config["min_observations"]]
        self.counts["pruned"] = len(few)
        t1 = time.perf_counter()
        self._disambiguate()
        t2 = time.perf_counter()
        self.timings["disambiguate"] += t2 - t1
        self.map = summarize(self.grid, self.instances, len(self.scan.meta.labels) + 1, self.config)
        objects = []
        for o, row in zip(self.instances, self.map.rows, strict=True):
            members = self.map.voxel_instance == o.id
            if members.sum() < 1:
                continue
            centres = voxel_centres(unpack(self.grid.index.codes[: len(self.grid)][members]), self.voxel)
            centre, size, yaw = fit_box(centres, self.voxel, self.config["trim_quantile"])
            objects.append(
                MapObject(
                    instance=o.id, probs=row.probs, score=row.belief, centre=centre, size=size,
                    yaw=yaw, corners_observed=np.ones(8, bool), observations=o.observations,
                    views=o.observations, first_seen=o.first_seen, last_seen=o.last_seen,
                    session=self.session,
                )
            )  # fmt: skip
        written = {o.instance for o in objects}
        self.counts["reobserve"] = sum(r.reobserve for r in self.map.rows if r.id in written)
        self.counts["reclassify"] = sum(r.reclassify for r in self.map.rows if r.id in written)
        self.counts["voxels"] = len(self.grid)
        self.counts["voxel_bytes"] = self.grid.nbytes()
        self.timings["finish"] += time.perf_counter() - t2 + (t1 - t0)
        return objects

    def _disambiguate(self) -> None:
        """Ask about the most semantically uncertain instances; answers become category evidence."""
        if self.disambiguator is None or not self.instances:
            return
        c = self.config
        opinion = category_opinion(np.array([o.evidence for o in self.instances]), c["category_prior_mass"])
        names = [*self.scan.meta.labels, "other"]
        order = np.argsort(-opinion.semantic)
        asked = 0
        for i in order[: c["vlm_max_instances"]]:
            if opinion.semantic[i] < c["reclassify_min"]:
                break
            o = self.instances[i]
            top3 = [int(k) for k in np.argsort(-opinion.probs[i])[:3]]
            crops = [Crop(self._rgb(v.index), v.box) for v in o.views]
            for name in self.disambiguator.ask(crops, [names[k] for k in top3], c["vlm_repeats"]):
                o.evidence[names.index(name)] += c["vlm_evidence"]
                self.counts["vlm_answers"] += 1
            asked += 1
        self.counts["vlm_instances"] = asked

    def _rgb(self, index: int) -> np.ndarray:
        return self.scan.load_frame(index, rgb=True, depth=False).rgb

    def resolved_links(self, written: set[int]) -> list[tuple[int, int, int]]:
        """(frame, det, instance) links with merged instances redirected, restricted to written ones."""

        def final(i: int) -> int:
            while i in self.redirect:
                i = self.redirect[i]
            return i

        out = [(f, d, final(i)) for f, d, i in self.links]
        return [link for link in out if link[2] in written]
