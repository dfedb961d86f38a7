"""Keypoints described with another detector's descriptor: SIFT's octave packing, SIFT-way adaptation
against OpenCV's own SIFT, and the unit-descriptor similarities."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipelines.localize.features import (
    Keypoints,
    adapt_to_sift,
    comparable,
    describe,
    detect,
    detect_and_describe,
    in_reference_of,
    in_unit_of,
    sift_octave,
    unit,
)


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    """A blob texture at several scales (uint8 grey, 320×240)."""
    rng = np.random.default_rng(0)
    img = sum(
        cv2.GaussianBlur(rng.standard_normal((240, 320)).astype(np.float32), (0, 0), s) * s
        for s in (1.5, 3, 6)
    )
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return img.astype(np.uint8)


def test_sift_octave_packing_matches_opencv_sift(image: np.ndarray) -> None:
    kps = detect(image, "sift", 1000)
    assert len(kps) > 200
    packed = sift_octave(kps.size)
    assert np.mean((packed & 0xFFFF) == (kps.octave & 0xFFFF)) > 0.99


def test_adapted_sift_keypoints_recover_sift_scale_and_orientation(image: np.ndarray) -> None:
    kps = detect(image, "sift", 1000)
    literal = kps.subset(np.arange(len(kps)))
    literal.size[:] = 31.0  # what ORB would hand over
    literal.angle[:] = 0.0
    adapted = adapt_to_sift(image, literal)
    d_angle = np.abs((adapted.angle - kps.angle + 180) % 360 - 180)
    ratio = adapted.size / kps.size
    # SIFT duplicates a keypoint for each secondary orientation peak; the main peak agrees
    assert np.mean(d_angle < 10) > 0.5
    assert 0.85 < np.median(ratio) < 1.2


def test_foreign_keypoints_get_sift_descriptors_and_akaze_refuses(image: np.ndarray) -> None:
    orb = detect(image, "orb", 500)
    kept, desc = describe(image, orb, "sift")
    assert desc.shape == (len(kept), 128) and desc.dtype == np.uint8 and len(kept) > 0.9 * len(orb)
    assert comparable("sift", "orb") and not comparable("akaze", "orb") and comparable("akaze", "akaze")
    with pytest.raises(ValueError, match="akaze descriptors cannot be computed at orb keypoints"):
        describe(image, orb, "akaze")


def test_orb_sizes_are_described_in_sift_unit_once(image: np.ndarray) -> None:
    orb = detect(image, "orb", 300)
    # ORB's 31-px patch at scale 1 is SIFT's 2·1.6 px: a level-l keypoint becomes 3.2·1.2^l
    assert np.allclose(in_unit_of(np.array([31.0, 31.0 * 1.2]), "orb", "sift"), [3.2, 3.2 * 1.2])
    assert np.allclose(in_unit_of(np.array([7.0]), "akaze", "sift"), [7.0])  # not converted
    literal, _ = describe(image, orb, "sift")
    assert len(literal) > 0.5 * len(orb)
    adapted = adapt_to_sift(image, orb)  # sizes in SIFT's unit already
    _, d_adapted = describe(image, adapted, "sift")
    as_sift = Keypoints("sift", adapted.xy, adapted.size, adapted.angle, adapted.response, adapted.octave)
    _, d_as_sift = describe(image, as_sift, "sift")  # SIFT's own keypoints are never converted
    assert np.array_equal(d_adapted, d_as_sift)
    shrunk = Keypoints("orb", adapted.xy, adapted.size, adapted.angle, adapted.response, adapted.octave)
    _, d_shrunk = describe(image, shrunk, "sift")  # the same sizes read as ORB's: converted
    assert not np.array_equal(d_adapted[: len(d_shrunk)], d_shrunk[: len(d_adapted)])


def test_unit_similarities() -> None:
    rng = np.random.default_rng(1)
    binary = rng.integers(0, 256, (5, 32), dtype=np.uint8)
    u = unit(binary, "orb")
    hamming = np.array([[cv2.norm(a, b, cv2.NORM_HAMMING) for b in binary] for a in binary])
    np.testing.assert_allclose(u @ u.T, 1 - 2 * hamming / 256, atol=1e-6)
    sift = rng.integers(0, 100, (5, 128)).astype(np.uint8)
    r = unit(sift, "sift")
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1, atol=1e-6)
    np.testing.assert_allclose(
        r[0] @ r[1], np.sum(np.sqrt(sift[0] / sift[0].sum() * sift[1] / sift[1].sum())), atol=1e-5
    )


def test_detect_and_describe_keeps_the_strongest(image: np.ndarray) -> None:
    kps, desc = detect_and_describe(image, "sift", 100)
    assert len(kps) == 100 == len(desc)
    assert np.all(np.diff(kps.response) <= 1e-9)


def test_brisk_angles_are_turned_into_sift_reference(image: np.ndarray) -> None:
    # BRISK's own orientation at SIFT's keypoints, against SIFT's: 180° apart before the conversion
    sift = detect(image, "sift", 800)
    cv_kps = [cv2.KeyPoint(float(x), float(y), 12.0, 0.0, 1.0, 0, i) for i, (x, y) in enumerate(sift.xy)]
    cv_kps, _ = cv2.xfeatures2d.BRISK_create().compute(image, cv_kps)
    idx = np.array([k.class_id for k in cv_kps])
    brisk = np.array([k.angle for k in cv_kps], np.float32)
    assert len(idx) > 200

    def mean_offset(angle: np.ndarray) -> tuple[float, float]:
        z = np.mean(np.exp(1j * np.radians(angle - sift.angle[idx])))
        return float(np.degrees(np.angle(z))), float(abs(z))

    raw, raw_strength = mean_offset(brisk)
    converted, _ = mean_offset(in_reference_of(brisk, "brisk", "sift"))
    assert raw_strength > 0.3  # the two orientations agree up to the reference
    assert abs(abs(raw) - 180) < 15
    assert abs(converted) < 15
    assert np.allclose(in_unit_of(np.array([12.0]), "brisk", "sift"), [3.2])  # the pattern's 12 px
