"""The simulated detector of `semmap synth`: panoptic detections with an honest, documented error model.

The renderer hands over each frame's instance and stuff images; this module turns them into what a
panoptic network would have given: thing detections (a probability vector over the scan's labels
plus `other`, a score, a noisy mask and its box), false positives, and one stuff segment per visible
wall / floor / ceiling. The object and detection metrics of semmap are only meaningful if these
errors are realistic, so every error source is explicit and has a preset parameter
(docs/detections-format.md describes the model, the schemas and the presets' values):

- misses: p_detect = p_max · σ((ln a − ln area50) / area_width) · σ((v − visible50) / visible_width), with
  a the visible area (pixels, expressed at 640×480) and v the visible fraction: visible pixels over the
  unoccluded projected area (`full_area` when the renderer gives it, else the area of the visible
  pixels' convex hull, which sees occluders that cut holes or notches but not those that cut straight);
- confusions: the top mass is q = 0.5 + 0.5·B, B ~ Beta around a per-instance mean, and the argmax is
  the object's confusable partner (a fixed similar in-set class, or `other` when it has none) with
  probability 1 − q, so the top mass is calibrated and errors persist per object as they do in video;
- out-of-set objects: with a per-instance rate they get their nearest in-set class (OOD_NEAREST) with a
  high top mass and score; otherwise the argmax is `other`;
- false positives: a Poisson number per frame, ellipses placed preferably on stuff and depth or
  instance edges (the textured places detectors hallucinate on), low-to-mid scores;
- masks: the true mask's signed distance plus a random offset (erosion / dilation) and a smooth random
  displacement field, both relative to the object's equivalent radius; boxes enclose the noisy mask and
  grow outwards by a random margin.

Randomness: one generator per frame seeded by (seed, frame) and one per instance by (seed, instance),
so the same seed gives the same output and a frame's detections do not depend on the other frames.
Masks are kept as PNG bytes (a few hundred bytes each) until `write`, so memory stays small.

Only the generator uses this module; the methods never see its tables (`synth/` shares no code with them).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy import ndimage

from pipelines.io.detections import Detections, write_detections
from pipelines.io.masks import encode_mask, mask_name
from pipelines.io.tables.gt import DETECTIONS_TRUTH, OBJECT_VISIBILITY
from pipelines.io.tables.scan import DETECTIONS

if TYPE_CHECKING:
    from pipelines.io.scan_writer import ScanWriter

OTHER = "other"
STUFF_CLASSES: dict[int, str] = {1: "wall", 2: "floor", 3: "ceiling"}
VGA_AREA = 640.0 * 480.0  # areas and lengths of the presets are pixels at 640×480, scaled with the image

# Groups of COCO classes a detector mixes up; an object's confusable partners are the other members of
# its groups that are in the label set.
CONFUSION_GROUPS: tuple[tuple[str, ...], ...] = (
    ("cup", "wine glass", "bowl"),
    ("bottle", "vase"),
    ("vase", "potted plant"),
    ("couch", "chair", "bench"),
    ("couch", "bed"),
    ("tv", "laptop"),
    ("laptop", "book", "keyboard"),
    ("cell phone", "remote"),
    ("mouse", "remote"),
    ("oven", "microwave", "toaster"),
    ("refrigerator", "oven"),
    ("sink", "toilet"),
    ("handbag", "backpack", "suitcase"),
)

# The in-set class an out-of-set object is mistaken for (what closed-set COCO detectors call them).
OOD_NEAREST: dict[str, str] = {
    "desk": "dining table",
    "table": "dining table",
    "coffee table": "dining table",
    "counter": "dining table",
    "nightstand": "refrigerator",
    "cabinet": "refrigerator",
    "wardrobe": "refrigerator",
    "dresser": "refrigerator",
    "shelf": "refrigerator",
    "bookshelf": "refrigerator",
    "door": "refrigerator",
    "armchair": "chair",
    "stool": "chair",
    "office chair": "chair",
    "sofa": "couch",
    "blanket": "bed",
    "monitor": "tv",
    "picture": "tv",
    "painting": "tv",
    "whiteboard": "tv",
    "mirror": "tv",
    "window": "tv",
    "computer": "laptop",
    "tablet": "cell phone",
    "lamp": "vase",
    "table lamp": "vase",
    "flower pot": "vase",
    "planter": "potted plant",
    "picture frame": "tv",
    "file cabinet": "refrigerator",
    "rug": "bed",
    "jar": "vase",
    "plant": "potted plant",
    "pillow": "teddy bear",
    "cushion": "teddy bear",
    "box": "suitcase",
    "trash can": "suitcase",
    "basket": "bowl",
    "printer": "microwave",
    "stove": "oven",
    "washing machine": "oven",
    "radiator": "oven",
    "bathtub": "sink",
    "curtain": "umbrella",
    "fan": "clock",
}
# Out-of-set classes missing from OOD_NEAREST map to one of these by a stable hash of the name.
OOD_FALLBACK = ("chair", "dining table", "tv", "refrigerator", "vase", "suitcase", "potted plant", "book")
# The two spellings of COCO names in circulation (the 2017 annotations vs. Darknet's coco.names): the
# tables above use the first and match a label set that uses either.
COCO_SPELLINGS: tuple[tuple[str, str], ...] = (
    ("couch", "sofa"),
    ("tv", "tvmonitor"),
    ("dining table", "diningtable"),
    ("potted plant", "pottedplant"),
    ("motorcycle", "motorbike"),
    ("airplane", "aeroplane"),
)

# Fixed parts of the model (the same in every preset).
FP_AREA_FRACTION = (0.002, 0.03)  # false-positive ellipse area, log-uniform, as a fraction of the image
FP_ASPECT = (0.5, 2.0)  # its axis ratio, log-uniform
FP_TOP_PROB = (0.5, 0.9)  # uniform range of a false positive's top mass
FP_WEIGHT_BASE, FP_WEIGHT_STUFF, FP_WEIGHT_EDGE = 0.1, 1.0, 3.0  # where false positives land (per pixel)
EDGE_DEPTH_STEP_M = 0.05  # depth step that counts as an edge for false-positive placement
RUNNER_UP_SHARE = (0.5, 0.9)  # uniform share of the non-top mass that goes to the runner-up entry
REST_ALPHA = 0.3  # Dirichlet concentration spreading the remaining mass over all other entries
STUFF_SCORE = 1.0  # stuff segments carry no detection confidence


@dataclass(frozen=True)
class DetectorParams:
    """One preset of the error model; every key of DETECTOR_PRESETS is a field here."""

    p_max: float  # detection probability of a large, fully visible object
    area50_px: float  # visible area (px at 640×480) where the size term of p_detect is 1/2
    area_width: float  # width of the size logistic, in ln(px)
    visible50: float  # visible fraction where the occlusion term of p_detect is 1/2
    visible_width: float  # width of the occlusion logistic
    confusion_rate: float  # P(argmax ≠ true class) for an in-set object, = 1 − E[top mass] (≤ 0.5)
    instance_concentration: float  # Beta concentration of the per-instance mean (small: errors persist)
    frame_concentration: float  # Beta concentration of each frame's draw around the instance mean
    ood_overconfident_rate: float  # P(an out-of-set object gets its nearest in-set class, overconfident)
    ood_top_prob: tuple[float, float]  # uniform range of that wrong class's mass
    smoothing: float  # mass spread uniformly over all K+1 entries (no probability is exactly 0)
    score_sigma: float  # std of objectness around p_detect; score = objectness · top mass
    fp_per_frame: float  # Poisson mean of false positives per frame
    fp_score: tuple[float, float]  # uniform range of their scores
    mask_offset_mean: float  # mean boundary offset / equivalent radius (+ dilates, − erodes)
    mask_offset_sigma: float  # std of that offset across detections
    mask_jitter: float  # std of the smooth boundary displacement / equivalent radius
    jitter_length: float  # correlation length of that displacement / equivalent radius
    radius_range_px: tuple[float, float]  # clip of the equivalent radius (px at 640×480): small objects
    # get relatively more noise, walls bounded noise
    box_jitter: float  # std of the outward (half-normal) growth of each box side / box side length
    stuff_min_area: float  # fraction of the image a stuff class must cover to be reported

    def __post_init__(self) -> None:
        if not 0.0 <= self.confusion_rate <= 0.5:
            raise ValueError(f"confusion_rate must be in [0, 0.5], got {self.confusion_rate}")


DETECTOR_PRESETS: dict[str, dict] = {
    # Few misses (only tiny or almost hidden objects), no confusions, no false positives, tight masks.
    "clean": dict(
        p_max=0.995,
        area50_px=40.0,
        area_width=0.35,
        visible50=0.10,
        visible_width=0.04,
        confusion_rate=0.0,
        instance_concentration=8.0,
        frame_concentration=20.0,
        ood_overconfident_rate=0.0,
        ood_top_prob=(0.8, 0.97),
        smoothing=0.01,
        score_sigma=0.02,
        fp_per_frame=0.0,
        fp_score=(0.1, 0.5),
        mask_offset_mean=0.0,
        mask_offset_sigma=0.015,
        mask_jitter=0.012,
        jitter_length=0.6,
        radius_range_px=(20.0, 60.0),
        box_jitter=0.0,
        stuff_min_area=0.005,
    ),
    # A good COCO-trained panoptic network on indoor video (Mask R-CNN / Mask2Former class).
    "realistic": dict(
        p_max=0.97,
        area50_px=300.0,
        area_width=0.5,
        visible50=0.35,
        visible_width=0.08,
        confusion_rate=0.10,
        instance_concentration=6.0,
        frame_concentration=20.0,
        ood_overconfident_rate=0.6,
        ood_top_prob=(0.75, 0.95),
        smoothing=0.01,
        score_sigma=0.08,
        fp_per_frame=0.25,
        fp_score=(0.1, 0.5),
        mask_offset_mean=-0.01,
        mask_offset_sigma=0.08,
        mask_jitter=0.07,
        jitter_length=0.5,
        radius_range_px=(20.0, 60.0),
        box_jitter=0.03,
        stuff_min_area=0.005,
    ),
    # A small real-time detector in bad light: many misses, frequent confusions, spurious boxes.
    "harsh": dict(
        p_max=0.90,
        area50_px=900.0,
        area_width=0.6,
        visible50=0.5,
        visible_width=0.10,
        confusion_rate=0.22,
        instance_concentration=4.0,
        frame_concentration=12.0,
        ood_overconfident_rate=0.85,
        ood_top_prob=(0.8, 0.98),
        smoothing=0.01,
        score_sigma=0.12,
        fp_per_frame=1.0,
        fp_score=(0.1, 0.6),
        mask_offset_mean=0.03,
        mask_offset_sigma=0.16,
        mask_jitter=0.13,
        jitter_length=0.4,
        radius_range_px=(20.0, 60.0),
        box_jitter=0.06,
        stuff_min_area=0.005,
    ),
}


@dataclass(frozen=True, slots=True)
class _Instance:
    """Per-object traits, drawn once: what it is confused with and how hard it is."""

    name: str
    true_index: int  # index in the label set, −1 when out of it
    partner: int  # the in-set class it is mistaken for (K = `other` when it has no confusable class)
    mean_b: float  # per-instance mean of B in the top mass q = 0.5 + 0.5·B
    ood_rate: float  # per-instance probability of an overconfident wrong label (out-of-set objects)


@dataclass(slots=True)
class _Det:
    """One output row with its truth; the mask is kept PNG-encoded."""

    kind: str
    label: str
    label_index: int
    score: float
    probs: np.ndarray
    box: np.ndarray
    png: bytes
    instance: int  # −1 false positive, 0 stuff
    true_label: str | None
    mask_iou: float | None
    frame: int = -1
    det: int = -1


def _sigmoid(x: float) -> float:
    return float(0.5 * (1.0 + np.tanh(0.5 * x)))


def _beta(rng: np.random.Generator, mean: float, concentration: float) -> float:
    """A Beta draw by mean and concentration; the degenerate means 0 and 1 are returned as they are."""
    if mean >= 1.0 or mean <= 0.0:
        return float(np.clip(mean, 0.0, 1.0))
    return float(rng.beta(mean * concentration, (1.0 - mean) * concentration))


def _expand(sl: tuple[slice, slice], margin: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    """The slices grown by `margin` on every side, clipped to the image."""
    return tuple(
        slice(max(s.start - margin, 0), min(s.stop + margin, n)) for s, n in zip(sl, shape, strict=True)
    )


def visible_fraction(mask: np.ndarray, full_area: int | None = None) -> float:
    """Visible pixels over the unoccluded projected area: `full_area` if known, else the convex hull."""
    area = int(np.count_nonzero(mask))
    if full_area is None:
        contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        hull = cv2.convexHull(np.concatenate(contours))
        # Hull of pixel centres plus half its perimeter plus one: exact for axis-aligned rectangles.
        full_area = cv2.contourArea(hull) + cv2.arcLength(hull, True) / 2.0 + 1.0
    return min(area / max(full_area, 1.0), 1.0)


class SimulatedDetector:
    """Streams frames through the error model of one preset; `write` puts the result into a scan."""

    def __init__(self, labels: list[str], objects: dict[int, tuple[str, bool]], preset: str, seed: int):
        if preset not in DETECTOR_PRESETS:
            raise ValueError(f"unknown detector preset {preset!r} (valid: {', '.join(DETECTOR_PRESETS)})")
        self.params = DetectorParams(**DETECTOR_PRESETS[preset])
        self.labels = list(labels)
        self.k = len(self.labels)
        self.seed = int(seed)
        self._index = {name: i for i, name in enumerate(self.labels)}
        self._lookup = dict(self._index)
        for a, b in COCO_SPELLINGS:
            for x, y in ((a, b), (b, a)):
                if y in self._index and x not in self._index:
                    self._lookup[x] = self._index[y]
        self._partners: list[list[int]] = [[] for _ in self.labels]
        for group in CONFUSION_GROUPS:
            members = [self._lookup[n] for n in group if n in self._lookup]
            for i in members:
                self._partners[i] += [j for j in members if j != i and j not in self._partners[i]]
        self._instances = {
            int(inst): self._traits(int(inst), name, in_set) for inst, (name, in_set) in objects.items()
        }
        scene = sorted({o.true_index for o in self._instances.values() if o.true_index >= 0})
        self._fp_classes = np.array(scene or range(self.k), dtype=int)
        self._dets: list[_Det] = []
        # (frame, instance, visible area, visible fraction, p_detect, detection, box of the visible pixels)
        self._visible: list[tuple[int, int, int, float, float, _Det | None, tuple[int, int, int, int]]] = []
        self._frames = 0

    # -- per-instance traits -------------------------------------------------------------------
    def _traits(self, inst: int, name: str, in_set: bool) -> _Instance:
        rng = np.random.default_rng((self.seed, 1, inst))
        p = self.params
        mean_b = _beta(rng, 1.0 - 2.0 * p.confusion_rate, p.instance_concentration)
        if in_set != (name in self._index):
            state = "in" if in_set else "out of"
            raise ValueError(f"object {inst}: {name!r} is marked {state} the label set, but it is not")
        if in_set:
            i = self._index[name]
            partner = int(rng.choice(self._partners[i])) if self._partners[i] else self.k
            return _Instance(name, i, partner, mean_b, 0.0)
        return _Instance(
            name,
            -1,
            self._nearest_in_set(name),
            mean_b,
            _beta(rng, p.ood_overconfident_rate, p.instance_concentration),
        )

    def _nearest_in_set(self, name: str) -> int:
        """The label set's other spelling of the name, OOD_NEAREST, else a stable hash into OOD_FALLBACK."""
        if name in self._lookup:
            return self._lookup[name]
        if OOD_NEAREST.get(name) in self._lookup:
            return self._lookup[OOD_NEAREST[name]]
        pool = sorted({self._lookup[n] for n in OOD_FALLBACK if n in self._lookup}) or list(range(self.k))
        return pool[zlib.crc32(name.encode()) % len(pool)]

    # -- the model -----------------------------------------------------------------------------
    def p_detect(self, area_px: float, visible: float, image_area: float = VGA_AREA) -> float:
        """Detection probability of an object with `area_px` visible pixels and visible fraction `visible`."""
        p = self.params
        size = (np.log(max(area_px, 1.0) * VGA_AREA / image_area) - np.log(p.area50_px)) / p.area_width
        return p.p_max * _sigmoid(size) * _sigmoid((visible - p.visible50) / p.visible_width)

    def _top_mass(self, rng: np.random.Generator, obj: _Instance) -> float:
        return 0.5 + 0.5 * _beta(rng, obj.mean_b, self.params.frame_concentration)

    def _classify(self, rng: np.random.Generator, obj: _Instance) -> tuple[int, float, int]:
        """(argmax entry, its mass, runner-up entry) for a detected object."""
        if obj.true_index < 0:
            if rng.random() < obj.ood_rate:
                return obj.partner, rng.uniform(*self.params.ood_top_prob), self.k
            return self.k, self._top_mass(rng, obj), obj.partner
        q = self._top_mass(rng, obj)
        if rng.random() < 1.0 - q:
            return obj.partner, q, obj.true_index
        return obj.true_index, q, obj.partner

    def _probs(self, rng: np.random.Generator, target: int, q: float, runner: int) -> np.ndarray:
        """K+1 probabilities: q on `target`, a share of the rest on `runner`, the remainder spread."""
        k1 = self.k + 1
        rest = rng.gamma(REST_ALPHA, size=k1)
        rest[[target, runner]] = 0.0
        share = rng.uniform(*RUNNER_UP_SHARE)
        probs = (1.0 - q) * (1.0 - share) * rest / max(rest.sum(), 1e-12)
        probs[runner] = (1.0 - q) * share
        probs[target] = q
        probs = (1.0 - self.params.smoothing) * probs / probs.sum() + self.params.smoothing / k1
        return (probs / probs.sum()).astype(np.float32)

    def _radius(self, area: float, image_area: float) -> float:
        """Equivalent radius √(area/π), clipped to `radius_range_px`: the unit of mask noise."""
        lo, hi = np.array(self.params.radius_range_px) * np.sqrt(image_area / VGA_AREA)
        return float(np.clip(np.sqrt(area / np.pi), lo, hi))

    def _margin(self, rho: float) -> int:
        p = self.params
        return int(np.ceil(rho * (abs(p.mask_offset_mean) + 4 * p.mask_offset_sigma + 4 * p.mask_jitter))) + 2

    def _perturb(self, rng: np.random.Generator, mask: np.ndarray, rho: float) -> np.ndarray:
        """Erode or dilate by a random offset and displace the boundary by a smooth random field."""
        p = self.params
        m = mask.astype(np.uint8)
        signed = cv2.distanceTransform(m, cv2.DIST_L2, 5) - cv2.distanceTransform(1 - m, cv2.DIST_L2, 5)
        signed -= 0.5 * np.sign(signed)  # pixel centres lie half a pixel inside or outside the boundary
        offset = max(rng.normal(p.mask_offset_mean, p.mask_offset_sigma), -0.8) * rho
        cell = max(p.jitter_length * rho, 2.0)
        grid = rng.standard_normal((int(mask.shape[0] / cell) + 2, int(mask.shape[1] / cell) + 2))
        field = cv2.resize(grid.astype(np.float32), mask.shape[::-1], interpolation=cv2.INTER_CUBIC)
        noisy = signed + offset + p.mask_jitter * rho * field > 0
        return noisy if noisy.any() else mask

    def _box(
        self, rng: np.random.Generator, noisy: np.ndarray, origin: tuple[int, int], shape: tuple[int, int]
    ) -> np.ndarray:
        """The noisy mask's box [x0, y0, x1, y1) grown outwards by a half-normal margin per side."""
        rows, cols = np.flatnonzero(noisy.any(axis=1)), np.flatnonzero(noisy.any(axis=0))
        y0, x0 = origin
        box = np.array([x0 + cols[0], y0 + rows[0], x0 + cols[-1] + 1, y0 + rows[-1] + 1], dtype=float)
        side = np.array([box[2] - box[0], box[3] - box[1]] * 2)
        grow = np.abs(rng.normal(0.0, self.params.box_jitter, 4)) * side * np.array([-1, -1, 1, 1])
        h, w = shape
        return np.clip(box + grow, 0.0, [w, h, w, h]).astype(np.float32)

    def _region(
        self, rng: np.random.Generator, truth: np.ndarray, sl: tuple[slice, slice], shape: tuple[int, int]
    ) -> tuple[bytes, np.ndarray, float]:
        """Perturb the true mask `truth` (the padded crop `sl` of the image): PNG bytes, box, mask IoU."""
        area = float(np.count_nonzero(truth))
        noisy = self._perturb(rng, truth, self._radius(area, shape[0] * shape[1]))
        full = np.zeros(shape, np.uint8)
        full[sl][noisy] = 255
        iou = np.count_nonzero(noisy & truth) / np.count_nonzero(noisy | truth)
        return encode_mask(full), self._box(rng, noisy, (sl[0].start, sl[1].start), shape), float(iou)

    # -- frames --------------------------------------------------------------------------------
    def detect(
        self,
        frame: int,
        instance: np.ndarray,
        stuff: np.ndarray,
        depth: np.ndarray,
        full_area: Mapping[int, int] | None = None,
    ) -> None:
        """Detect one frame; `full_area` (instance → unoccluded projected pixel count) is optional."""
        if instance.shape != stuff.shape or instance.shape != depth.shape:
            raise ValueError(
                f"frame {frame}: instance, stuff and depth shapes differ "
                f"({instance.shape}, {stuff.shape}, {depth.shape})"
            )
        if stuff.size and int(stuff.max()) > max(STUFF_CLASSES):
            raise ValueError(f"frame {frame}: stuff codes must be 0..{max(STUFF_CLASSES)}")
        rng = np.random.default_rng((self.seed, 0, frame))
        dets = self._things(rng, frame, instance, full_area or {})
        dets += self._false_positives(rng, instance, stuff, depth)
        dets.sort(key=lambda d: -d.score)
        dets += self._stuff(rng, stuff)
        for i, d in enumerate(dets):
            d.frame, d.det = int(frame), i
        self._dets += dets
        self._frames += 1

    def _things(
        self, rng: np.random.Generator, frame: int, instance: np.ndarray, full_area: Mapping[int, int]
    ) -> list[_Det]:
        image_area = float(instance.size)
        dets = []
        for inst, tight in enumerate(ndimage.find_objects(instance), start=1):
            if tight is None:
                continue
            if inst not in self._instances:
                raise ValueError(f"frame {frame}: instance {inst} is not among the detector's objects")
            crop = instance[tight] == inst
            area = int(np.count_nonzero(crop))
            vis = visible_fraction(crop, full_area.get(inst))
            p = self.p_detect(area, vis, image_area)
            det = None
            if rng.random() < p:
                det = self._thing(rng, self._instances[inst], inst, instance, tight, area, p)
                dets.append(det)
            box = (tight[1].start, tight[0].start, tight[1].stop, tight[0].stop)  # pixel edges, x0 y0 x1 y1
            self._visible.append((int(frame), inst, area, vis, p, det, box))
        return dets

    def _thing(
        self,
        rng: np.random.Generator,
        obj: _Instance,
        inst: int,
        instance: np.ndarray,
        tight: tuple[slice, slice],
        area: int,
        p: float,
    ) -> _Det:
        target, q, runner = self._classify(rng, obj)
        probs = self._probs(rng, target, q, runner)
        sl = _expand(tight, self._margin(self._radius(area, instance.size)), instance.shape)
        png, box, iou = self._region(rng, instance[sl] == inst, sl, instance.shape)
        objectness = float(np.clip(p + rng.normal(0.0, self.params.score_sigma), 0.05, 1.0))
        return _Det(
            "thing",
            self._name(target),
            target,
            objectness * float(probs[target]),
            probs,
            box,
            png,
            inst,
            obj.name,
            iou,
        )

    def _name(self, entry: int) -> str:
        return self.labels[entry] if entry < self.k else OTHER

    def _false_positives(
        self, rng: np.random.Generator, instance: np.ndarray, stuff: np.ndarray, depth: np.ndarray
    ) -> list[_Det]:
        n = rng.poisson(self.params.fp_per_frame)
        if n == 0:
            return []
        weight = _fp_weights(instance, stuff, depth).ravel()
        h, w = instance.shape
        dets = []
        cdf = np.cumsum(weight)
        for centre in np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"):
            cy, cx = divmod(int(centre), w)
            area = np.exp(rng.uniform(*np.log(FP_AREA_FRACTION))) * h * w
            aspect = np.exp(rng.uniform(*np.log(FP_ASPECT)))
            axes = np.sqrt(area / np.pi * np.array([aspect, 1.0 / aspect]))
            half = int(np.ceil(axes.max())) + self._margin(self._radius(area, h * w))
            sl = _expand((slice(cy, cy + 1), slice(cx, cx + 1)), half, (h, w))
            truth = np.zeros((sl[0].stop - sl[0].start, sl[1].stop - sl[1].start), np.uint8)
            cv2.ellipse(
                truth,
                (cx - sl[1].start, cy - sl[0].start),
                tuple(max(round(a), 1) for a in axes),
                rng.uniform(0.0, 180.0),
                0.0,
                360.0,
                1,
                -1,
            )
            target = int(rng.choice(self._fp_classes))
            partners = self._partners[target]
            runner = int(rng.choice(partners)) if partners else self.k
            probs = self._probs(rng, target, rng.uniform(*FP_TOP_PROB), runner)
            png, box, _ = self._region(rng, truth.astype(bool), sl, (h, w))
            dets.append(
                _Det(
                    "thing",
                    self._name(target),
                    target,
                    rng.uniform(*self.params.fp_score),
                    probs,
                    box,
                    png,
                    -1,
                    None,
                    None,
                )
            )
        return dets

    def _stuff(self, rng: np.random.Generator, stuff: np.ndarray) -> list[_Det]:
        """One segment per stuff class covering enough of the frame; probs put all mass on `other`."""
        dets = []
        probs = np.zeros(self.k + 1, np.float32)
        probs[self.k] = 1.0
        for code, tight in enumerate(ndimage.find_objects(stuff), start=1):
            area = 0 if tight is None else int(np.count_nonzero(stuff[tight] == code))
            if area < self.params.stuff_min_area * stuff.size:
                continue
            sl = _expand(tight, self._margin(self._radius(area, stuff.size)), stuff.shape)
            png, box, iou = self._region(rng, stuff[sl] == code, sl, stuff.shape)
            name = STUFF_CLASSES[code]
            dets.append(_Det("stuff", name, -1, STUFF_SCORE, probs, box, png, 0, name, iou))
        return dets

    # -- output --------------------------------------------------------------------------------
    def write(self, writer: ScanWriter) -> dict:
        """Write detections.parquet, masks/, gt/detections_truth.parquet and gt/object_visibility.parquet
        (with each visible object's true box, the evaluation's ground truth for detections)."""
        dets = self._dets
        paths = [mask_name(d.frame, d.det) for d in dets]
        for rel, d in zip(paths, dets, strict=True):
            writer.path(rel).write_bytes(d.png)
        write_detections(
            writer.path(DETECTIONS.name),
            Detections(
                frame=np.array([d.frame for d in dets], np.int32),
                det=np.array([d.det for d in dets], np.int32),
                label=np.array([d.label for d in dets], object),
                label_index=np.array([d.label_index for d in dets], np.int32),
                score=np.array([d.score for d in dets], np.float32),
                probs=np.array([d.probs for d in dets], np.float32).reshape(len(dets), self.k + 1),
                box=np.array([d.box for d in dets], np.float32).reshape(len(dets), 4),
                mask=np.array(paths, object),
                kind=np.array([d.kind for d in dets], object),
            ),
        )
        DETECTIONS_TRUTH.write(
            {
                "frame": [d.frame for d in dets],
                "det": [d.det for d in dets],
                "instance": [d.instance for d in dets],
                "true_label": [d.true_label for d in dets],
                "mask_iou": [d.mask_iou for d in dets],
            },
            writer.root,
        )
        vis = self._visible
        OBJECT_VISIBILITY.write(
            {
                "frame": [v[0] for v in vis],
                "instance": [v[1] for v in vis],
                "visible_area": [v[2] for v in vis],
                "visible_fraction": [v[3] for v in vis],
                "p_detect": [v[4] for v in vis],
                "det": [-1 if v[5] is None else v[5].det for v in vis],
                "box": [[float(c) for c in v[6]] for v in vis],
            },
            writer.root,
        )
        fp = sum(d.instance < 0 for d in dets)
        stuff = sum(d.kind == "stuff" for d in dets)
        missed = sum(v[5] is None for v in vis)
        return {
            "frames": self._frames,
            "rows": len(dets),
            "things": len(dets) - fp - stuff,
            "false_positives": fp,
            "stuff": stuff,
            "visible_objects": len(vis),
            "missed": missed,
        }


def _fp_weights(instance: np.ndarray, stuff: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Where false positives land: a little everywhere, more on stuff, most on instance and depth edges."""
    edge = np.zeros(instance.shape, bool)
    valid = depth > 0
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        a, b = tuple(a), tuple(b)
        step = (instance[a] != instance[b]) | (
            valid[a] & valid[b] & (np.abs(depth[a] - depth[b]) > EDGE_DEPTH_STEP_M)
        )
        edge[a] |= step
        edge[b] |= step
    return FP_WEIGHT_BASE + FP_WEIGHT_STUFF * (stuff > 0) + FP_WEIGHT_EDGE * edge
