"""Keypoint detectors, and describing keypoints of any detector with the map's descriptor.

Descriptors of two detectors cannot be compared, so a query's keypoints (from its own detector) are
described with the map's descriptor at those keypoints. OpenCV's SIFT reads a keypoint's pyramid
octave and layer from `KeyPoint.octave`; a foreign keypoint (ORB, AKAZE, BRISK) gets the octave and
layer that SIFT itself would give a keypoint of its size, so the descriptor is computed on the right
blur level with a window of the keypoint's own size ("literal" keypoints). Detectors write a
keypoint's scale in their own unit and its angle from their own reference direction, so both are
first converted into the descriptor's convention — constants of the two definitions, no look at the
image. Sizes (`SIZE_AT_SCALE_1`): ORB's `size` is its 31-pixel patch diameter at pyramid scale 1,
BRISK's its 12-pixel sampling-pattern diameter (OpenCV's `basicSize_`) times the layer's scale,
SIFT's is 2σ₀ = 3.2 pixels at scale 1, so an ORB keypoint of size 31·1.2^l is described by SIFT at
3.2·1.2^l: the scale ORB gave it, in SIFT's unit. AKAZE's unit is SIFT's (2σ) and is not converted.
Angles (`ANGLE_REFERENCE_DEG`): SIFT (gradient histogram), ORB (intensity centroid) and AKAZE
(derivative sum) give the direction dark to bright; OpenCV's BRISK angle (sum of long-pair gradients)
comes out the other way, 180° off (measured on kitchen frames: BRISK's angle at SIFT's own keypoints
minus SIFT's peaks at 178–180°, ORB's at 0 to −16° at keypoints both detect). `adapt_keypoints` also
replaces scale and orientation by SIFT's own estimates at the keypoint's position (the upper bound
where the query device could run SIFT's scale and orientation assignment).

Descriptors are stored as uint8 (SIFT values are ≤ 0.2·512 by construction; binary descriptors are
packed bits) and compared as unit vectors (`unit`): RootSIFT for SIFT, ±1/√bits for binary ones, so one
matrix product gives cosine similarities for every descriptor.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.localize.localize_config import DETECTORS

# Descriptors that can be computed at keypoints of any detector; AKAZE's MLDB needs its own.
DESCRIBES_ANY = ("sift", "orb", "brisk")
BINARY = ("orb", "akaze", "brisk")
_SIFT_SIGMA = 1.6
_SIFT_LAYERS = 3
_ORB_PATCH, _ORB_SCALE, _ORB_LEVELS = 31.0, 1.2, 8
_BRISK_PATTERN = 12.0
_ANY_COUNT = 1 << 16  # the keypoint cap of an extractor that only describes
# a keypoint's `size` at scale 1 in each detector's own definition (module docstring)
SIZE_AT_SCALE_1 = {"sift": 2 * _SIFT_SIGMA, "orb": _ORB_PATCH, "brisk": _BRISK_PATTERN}
# the direction each detector's angle 0 points to, relative to SIFT's (module docstring)
ANGLE_REFERENCE_DEG = {"sift": 0.0, "orb": 0.0, "akaze": 0.0, "brisk": 180.0}


@dataclass
class Keypoints:
    """N keypoints of one detector: pixel positions, OpenCV size (diameter, px), angle (deg), response."""

    detector: str
    xy: np.ndarray  # (N, 2) float32
    size: np.ndarray  # (N,) float32
    angle: np.ndarray  # (N,) float32
    response: np.ndarray  # (N,) float32
    octave: np.ndarray  # (N,) int32, the detector's own packing
    convention: str = ""  # whose size unit and angle reference size/angle are in: "" the detector's own

    def __len__(self) -> int:
        return len(self.xy)

    def subset(self, idx: np.ndarray) -> Keypoints:
        return Keypoints(
            self.detector,
            self.xy[idx],
            self.size[idx],
            self.angle[idx],
            self.response[idx],
            self.octave[idx],
            self.convention,
        )


def comparable(descriptor: str, detector: str) -> bool:
    """Whether `descriptor` can be computed at keypoints of `detector`."""
    return descriptor in DESCRIBES_ANY or descriptor == detector


@functools.lru_cache(maxsize=16)
def make_detector(name: str, max_keypoints: int) -> cv2.Feature2D:
    """The OpenCV detector (thresholds low enough that `max_keypoints` are found on indoor images);
    cached, since creating one costs up to ~10 ms (BRISK builds its sampling pattern) and OpenCV's
    detect/compute keep no state between calls."""
    if name == "sift":
        return cv2.SIFT_create(nfeatures=max_keypoints)
    if name == "orb":
        return cv2.ORB_create(nfeatures=max_keypoints)
    if name == "akaze":
        return cv2.xfeatures2d.AKAZE_create(threshold=0.0003)
    if name == "brisk":
        return cv2.xfeatures2d.BRISK_create(thresh=15)
    raise ValueError(f"unknown detector {name!r} (valid: {', '.join(DETECTORS)})")


def detect(gray: np.ndarray, detector: str, max_keypoints: int) -> Keypoints:
    """The strongest `max_keypoints` keypoints of `detector` in a uint8 grey image."""
    kps = make_detector(detector, max_keypoints).detect(gray, None)
    if len(kps) > max_keypoints:
        kps = sorted(kps, key=lambda k: -k.response)[:max_keypoints]
    return _from_cv(detector, kps)


def detect_and_describe(gray: np.ndarray, detector: str, max_keypoints: int) -> tuple[Keypoints, np.ndarray]:
    """Keypoints and their own descriptors (uint8) in one pass of the detector (SIFT builds its scale
    space once), the strongest `max_keypoints` kept."""
    kps, desc = make_detector(detector, max_keypoints).detectAndCompute(gray, None)
    if desc is None or not kps:
        return _from_cv(detector, []), np.zeros((0, descriptor_bytes(detector)), np.uint8)
    order = np.argsort([-k.response for k in kps], kind="stable")[:max_keypoints]
    if detector == "sift":
        desc = np.clip(np.rint(desc), 0, 255)
    return _from_cv(detector, [kps[i] for i in order]), desc[order].astype(np.uint8)


def query_keypoints(gray: np.ndarray, detector: str, max_keypoints: int, adapt: bool) -> Keypoints:
    """A query's keypoints: its detector's, literal or (`adapt`) with SIFT's scale and orientation."""
    kps = detect(gray, detector, max_keypoints)
    return adapt_to_sift(gray, kps) if adapt else kps


def query_detectors(descriptor: str) -> list[str]:
    """The detectors other than the map's own whose keypoints a map with `descriptor` can describe."""
    return [d for d in DETECTORS if d != descriptor and comparable(descriptor, d)]


def describe(gray: np.ndarray, kps: Keypoints, descriptor: str) -> tuple[Keypoints, np.ndarray]:
    """Describe `kps` with `descriptor`; returns the keypoints kept (borders drop some) and uint8 rows."""
    if not comparable(descriptor, kps.detector):
        raise ValueError(f"{descriptor} descriptors cannot be computed at {kps.detector} keypoints")
    if len(kps) == 0:
        return kps, np.zeros((0, descriptor_bytes(descriptor)), np.uint8)
    octave, size, angle = kps.octave, kps.size, kps.angle
    if descriptor != kps.detector:
        convention = kps.convention or kps.detector
        size = in_unit_of(kps.size, convention, descriptor)
        angle = in_reference_of(kps.angle, convention, descriptor)
        octave = sift_octave(size) if descriptor == "sift" else orb_octave(size)
    cv_kps = [
        cv2.KeyPoint(float(x), float(y), float(s), float(a), float(r), int(o), i)
        for i, ((x, y), s, a, r, o) in enumerate(zip(kps.xy, size, angle, kps.response, octave, strict=True))
    ]
    extractor = make_detector(descriptor, _ANY_COUNT)  # describes every keypoint it is given
    cv_kps, desc = extractor.compute(gray, cv_kps)
    if desc is None or not cv_kps:
        return kps.subset(np.zeros(0, int)), np.zeros((0, descriptor_bytes(descriptor)), np.uint8)
    kept = np.array([k.class_id for k in cv_kps], dtype=int)
    if descriptor == "sift":
        desc = np.clip(np.rint(desc), 0, 255)
    return kps.subset(kept), desc.astype(np.uint8)


def in_unit_of(size: np.ndarray, detector: str, descriptor: str) -> np.ndarray:
    """Keypoint sizes of `detector` in the unit of `descriptor` (SIZE_AT_SCALE_1; unchanged when either
    unit is not known)."""
    if detector in SIZE_AT_SCALE_1 and descriptor in SIZE_AT_SCALE_1:
        return np.asarray(size, np.float32) * np.float32(
            SIZE_AT_SCALE_1[descriptor] / SIZE_AT_SCALE_1[detector]
        )
    return np.asarray(size, np.float32)


def in_reference_of(angle: np.ndarray, detector: str, descriptor: str) -> np.ndarray:
    """Keypoint angles (deg) of `detector` measured from the reference direction of `descriptor`
    (ANGLE_REFERENCE_DEG; unchanged when either is not known)."""
    offset = ANGLE_REFERENCE_DEG.get(descriptor, 0.0) - ANGLE_REFERENCE_DEG.get(detector, 0.0)
    if detector not in ANGLE_REFERENCE_DEG or descriptor not in ANGLE_REFERENCE_DEG or offset == 0:
        return np.asarray(angle, np.float32)
    return ((np.asarray(angle, np.float64) + offset) % 360.0).astype(np.float32)


def descriptor_bytes(descriptor: str) -> int:
    return {"sift": 128, "orb": 32, "akaze": 61, "brisk": 64}[descriptor]


def unit(desc: np.ndarray, descriptor: str) -> np.ndarray:
    """Descriptors as float32 unit rows whose dot products are similarities in [-1, 1].

    SIFT: RootSIFT (L1-normalize, square root), whose dot product is the Hellinger kernel. Binary:
    bits as ±1/√bits, whose dot product is 1 − 2·hamming/bits.
    """
    if descriptor in BINARY:
        bits = np.unpackbits(desc, axis=1).astype(np.float32)
        return (2.0 * bits - 1.0) / np.sqrt(np.float32(bits.shape[1]))
    d = desc.astype(np.float32)
    d /= np.maximum(d.sum(axis=1, keepdims=True), 1e-9)
    return np.sqrt(d)


def sift_octave(size: np.ndarray) -> np.ndarray:
    """OpenCV SIFT's packed octave/layer for keypoints of diameter `size` (size = 2·1.6·2^(o + l/3))."""
    x = np.log2(np.maximum(np.asarray(size, float), 1e-3) / (2 * _SIFT_SIGMA))
    o = np.clip(np.floor(x - 0.5 / _SIFT_LAYERS), -1, 6).astype(int)
    layer = np.clip(np.rint((x - o) * _SIFT_LAYERS), 1, _SIFT_LAYERS).astype(int)
    return ((o & 255) | (layer << 8)).astype(np.int32)


def orb_octave(size: np.ndarray) -> np.ndarray:
    """ORB's pyramid level of keypoints of diameter `size` (size = 31·1.2^level)."""
    level = np.rint(np.log(np.maximum(np.asarray(size, float), 1.0) / _ORB_PATCH) / np.log(_ORB_SCALE))
    return np.clip(level, 0, _ORB_LEVELS - 1).astype(np.int32)


def adapt_to_sift(gray: np.ndarray, kps: Keypoints) -> Keypoints:
    """The keypoints with SIFT's scale (DoG scale selection) and orientation (gradient histogram) at
    their positions: how SIFT would have sized and oriented a keypoint found there."""
    space = _DogSpace(gray)
    o, layer = space.select_scale(kps.xy)
    size = (2 * _SIFT_SIGMA * 2.0 ** (o + layer / _SIFT_LAYERS)).astype(np.float32)
    angle = space.orientation(kps.xy, o, layer)
    return Keypoints(kps.detector, kps.xy, size, angle, kps.response, sift_octave(size), "sift")


class _DogSpace:
    """SIFT's Gaussian scale space (octave −1 is the image upsampled ×2), for scale and orientation."""

    def __init__(self, gray: np.ndarray, octaves: int = 6):
        img = gray.astype(np.float32) / 255.0
        base = cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_LINEAR)
        base = cv2.GaussianBlur(base, (0, 0), np.sqrt(_SIFT_SIGMA**2 - 1.0))  # 0.5 px blur ×2 = 1.0
        k = 2.0 ** (1.0 / _SIFT_LAYERS)
        self.first = -1
        self.gauss: list[list[np.ndarray]] = []
        for _ in range(octaves):
            layers = [base]
            for i in range(1, _SIFT_LAYERS + 3):
                prev, cur = _SIFT_SIGMA * k ** (i - 1), _SIFT_SIGMA * k**i
                layers.append(cv2.GaussianBlur(layers[-1], (0, 0), np.sqrt(cur**2 - prev**2)))
            self.gauss.append(layers)
            base = layers[_SIFT_LAYERS][::2, ::2]
            if min(base.shape) < 16:
                break

    def select_scale(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Octave and layer (1..3) of the largest |DoG| at each position, over every scale."""
        best = np.full(len(xy), -1.0, np.float32)
        octave = np.zeros(len(xy), int)
        layer = np.ones(len(xy), int)
        for oi, layers in enumerate(self.gauss):
            o = oi + self.first
            p = (xy.astype(np.float32) + 0.5) / np.float32(2.0**o) - 0.5
            for li in range(1, _SIFT_LAYERS + 1):
                dog = np.abs(_bilinear(layers[li + 1] - layers[li], p))
                better = dog > best
                best[better], octave[better], layer[better] = dog[better], o, li
        return octave, layer

    def orientation(self, xy: np.ndarray, octave: np.ndarray, layer: np.ndarray) -> np.ndarray:
        """SIFT's dominant gradient orientation (36 bins, smoothed, parabolic peak), as OpenCV's angle."""
        angle = np.zeros(len(xy), np.float32)
        for o in np.unique(octave):
            for li in np.unique(layer[octave == o]):
                sel = np.flatnonzero((octave == o) & (layer == li))
                img = self.gauss[o - self.first][li]
                sigma = 1.5 * _SIFT_SIGMA * 2.0 ** (li / _SIFT_LAYERS)
                p = np.rint((xy[sel] + 0.5) / 2.0**o - 0.5).astype(int)
                angle[sel] = _dominant_angle(img, p, sigma)
        return angle


def _dominant_angle(img: np.ndarray, p: np.ndarray, sigma: float, bins: int = 36) -> np.ndarray:
    """OpenCV calcOrientationHist at integer pixels p (N, 2), Gaussian window sigma, as KeyPoint.angle."""
    r = round(3 * sigma)
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    dx, dy = dx.ravel(), dy.ravel()
    h, w = img.shape
    x = p[:, :1] + dx
    y = p[:, 1:] + dy
    ok = (x > 0) & (x < w - 1) & (y > 0) & (y < h - 1)
    xc, yc = np.clip(x, 1, w - 2), np.clip(y, 1, h - 2)
    gx = img[yc, xc + 1] - img[yc, xc - 1]
    gy = img[yc - 1, xc] - img[yc + 1, xc]  # OpenCV's sign: y up
    weight = np.exp(-(dx**2 + dy**2) / (2 * sigma**2))[None, :] * np.hypot(gx, gy) * ok
    ori = np.degrees(np.arctan2(gy, gx)) % 360.0
    b = np.rint(ori * bins / 360.0).astype(int) % bins
    n = len(p)
    hist = np.bincount((np.arange(n)[:, None] * bins + b).ravel(), weight.ravel(), n * bins).reshape(n, bins)
    hist = (
        (np.roll(hist, 2, 1) + np.roll(hist, -2, 1)) / 16
        + (np.roll(hist, 1, 1) + np.roll(hist, -1, 1)) * 4 / 16
        + hist * 6 / 16
    )
    k = hist.argmax(axis=1)
    rows = np.arange(n)
    left, mid, right = hist[rows, (k - 1) % bins], hist[rows, k], hist[rows, (k + 1) % bins]
    denom = left - 2 * mid + right
    shift = np.where(np.abs(denom) > 1e-12, 0.5 * (left - right) / np.where(denom == 0, 1, denom), 0.0)
    peak = ((k + shift) % bins) * 360.0 / bins
    return ((360.0 - peak) % 360.0).astype(np.float32)


def _bilinear(img: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Bilinear samples of img at pixel positions p (N, 2), clamped at the border."""
    if len(p) == 0:
        return np.zeros(0, np.float32)
    maps = p.astype(np.float32).reshape(1, -1, 2)
    return cv2.remap(img, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1)


def _from_cv(detector: str, kps: list[cv2.KeyPoint]) -> Keypoints:
    n = len(kps)
    return Keypoints(
        detector,
        np.array([k.pt for k in kps], np.float32).reshape(n, 2),
        np.array([k.size for k in kps], np.float32),
        np.array([k.angle for k in kps], np.float32),
        np.array([k.response for k in kps], np.float32),
        np.array([k.octave for k in kps], np.int32),
    )
