"""The spatio-temporal refinement of one frame's detections given the tracks of the frames before.

Fernandez-Chaves et al., "Exploiting Spatio-Temporal Coherence for Video Object Detection in Robotics"
(CAIP 2021): the tracks are propagated into the current frame by the camera motion (propagation.py),
matched with its detections by IoU (association.py), their class beliefs updated by the recursive
Bayesian filter (tracks.py), and tracks the detector missed are re-proposed with decaying confidence
once they pass the checks of reproposal.py. State is the live tracks only: memory does not grow with
the length of the sequence.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from pipelines.core.boxes2d import box_iou
from pipelines.core.camera import PinholeCamera
from pipelines.detections.association import associate, suppress
from pipelines.detections.propagation import (
    MaskCrop,
    motion_homography,
    object_depth,
    predicted_depth,
    propagate_box,
    warp_mask,
)
from pipelines.detections.reproposal import bounds_ok, depth_ok
from pipelines.detections.tracks import Anchor, Track

# What `Refiner.counts` counts (the stage's manifest reports every key, zeros included).
COUNTS = (
    "matched", "tracks_started", "reproposed", "rejected_score", "rejected_bounds", "rejected_duplicate",
    "rejected_depth", "plane_homographies", "rotation_homographies",
)  # fmt: skip


@dataclass
class FrameInput:
    """One frame: pose, depth (None without), and its thing detections (n rows)."""

    frame: int
    T_world_cam: np.ndarray
    depth: np.ndarray | None
    boxes: np.ndarray  # (n, 4) pixel-edge
    probs: np.ndarray  # (n, K+1)
    scores: np.ndarray  # (n,)
    masks: list[MaskCrop | None]


@dataclass
class OutputRow:
    """A refined thing: its track, the detection it came from (−1: re-proposed), class belief, score,
    box; `mask` is the warped mask of a re-proposal (a detection keeps its own mask file)."""

    track: int
    source: int
    probs: np.ndarray
    score: float
    box: np.ndarray
    mask: MaskCrop | None = None


@dataclass
class _Candidate:
    track: Track
    score: float
    box: np.ndarray
    mask: MaskCrop | None


class Refiner:
    """Holds the live tracks; `step` refines one frame (frames in time order)."""

    def __init__(self, camera: PinholeCamera, config: dict):
        self.camera = camera
        self.K = camera.K
        self.config = config
        self.use_depth = config["depth"] == "auto"
        self.tracks: list[Track] = []
        self.next_id = 0
        self.counts: Counter[str] = Counter(dict.fromkeys(COUNTS, 0))

    def _anchor(self, f: FrameInput, j: int) -> Anchor:
        depth = None
        if self.use_depth and f.depth is not None:
            depth = object_depth(f.depth, f.boxes[j], f.masks[j], self.config["min_depth_pixels"])
        return Anchor(f.frame, f.T_world_cam, f.boxes[j].astype(float), f.masks[j], depth)

    def step(self, f: FrameInput) -> list[OutputRow]:
        """The refined things of frame f: every detection (matched or starting a track), then the
        verified re-proposals."""
        c, W, H = self.config, self.camera.width, self.camera.height
        homographies, boxes, inside = [], np.full((len(self.tracks), 4), np.nan), np.zeros(len(self.tracks))
        for i, tr in enumerate(self.tracks):
            depth = tr.anchor.depth  # None without depth (or with `depth = "off"`)
            self.counts["plane_homographies" if depth is not None else "rotation_homographies"] += 1
            homographies.append(motion_homography(self.K, tr.anchor.T_world_cam, f.T_world_cam, depth))
            boxes[i], inside[i] = propagate_box(homographies[-1], tr.anchor.box, W, H)
        track_probs = np.array([t.probs for t in self.tracks]) if self.tracks else None
        m = associate(boxes, f.boxes, c["iou_min"], track_probs, f.probs, c["class_weight"])
        out: list[OutputRow] = []
        for i, j in m.pairs:
            tr = self.tracks[i]
            tr.observe(self._anchor(f, j), f.probs[j], f.scores[j], c["transition_mix"], c["likelihood_mix"])
            out.append(OutputRow(tr.id, int(j), tr.probs, float(f.scores[j]), f.boxes[j]))
        self.counts["matched"] += len(m.pairs)
        for j in m.unmatched_detections:
            tr = Track.start(self.next_id, self._anchor(f, j), f.probs[j], f.scores[j], c["likelihood_mix"])
            self.next_id += 1
            self.tracks.append(tr)
            out.append(OutputRow(tr.id, int(j), tr.probs, float(f.scores[j]), f.boxes[j]))
        self.counts["tracks_started"] += len(m.unmatched_detections)
        candidates = []
        for i in m.unmatched_tracks:
            tr = self.tracks[i]
            tr.misses += 1
            if tr.misses <= c["max_misses"] and tr.hits >= c["min_hits"]:
                cand = self._reproposal(tr, homographies[i], boxes[i], inside[i], f)
                if cand is not None:
                    candidates.append(cand)
        self.tracks = [t for t in self.tracks if t.misses <= c["max_misses"]]
        for cand in self._distinct(candidates):
            out.append(OutputRow(cand.track.id, -1, cand.track.probs, cand.score, cand.box, cand.mask))
        return out

    def _reproposal(
        self, tr: Track, H_ab: np.ndarray, box: np.ndarray, inside: float, f: FrameInput
    ) -> _Candidate | None:
        """The re-proposal of a missed track, or None (the reason is counted)."""
        c, W, H = self.config, self.camera.width, self.camera.height
        score = tr.reproposal_score(c["decay"])
        if score < c["min_score"]:
            self.counts["rejected_score"] += 1
            return None
        if not bounds_ok(box, inside, c["min_inside"]):
            self.counts["rejected_bounds"] += 1
            return None
        if len(f.boxes) and box_iou(box[None], f.boxes).max() >= c["duplicate_iou"]:
            self.counts["rejected_duplicate"] += 1
            return None
        mask = None
        if tr.anchor.mask is not None:
            mask = warp_mask(tr.anchor.mask, H_ab, box, W, H)
            if not mask.pixels.any():
                self.counts["rejected_bounds"] += 1
                return None
            tight = mask.box()
            box = np.concatenate([np.minimum(box[:2], tight[:2]), np.maximum(box[2:], tight[2:])])  # ⊇ mask
        if self.use_depth and f.depth is not None and tr.anchor.depth is not None:
            z_pred = predicted_depth(
                self.K, tr.anchor.T_world_cam, f.T_world_cam, tr.anchor.box, tr.anchor.depth
            )
            if not depth_ok(f.depth, box, mask, z_pred, c):
                self.counts["rejected_depth"] += 1
                return None
        return _Candidate(tr, score, box.astype(np.float32), mask)

    def _distinct(self, candidates: list[_Candidate]) -> list[_Candidate]:
        """Re-proposals after non-maximum suppression among themselves (two tracks of one object)."""
        if len(candidates) < 2:
            self.counts["reproposed"] += len(candidates)
            return candidates
        boxes, scores = [x.box for x in candidates], [x.score for x in candidates]
        kept = [candidates[k] for k in suppress(boxes, scores, self.config["duplicate_iou"])]
        self.counts["rejected_duplicate"] += len(candidates) - len(kept)
        self.counts["reproposed"] += len(kept)
        return kept
