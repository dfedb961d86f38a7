"""Mask PNGs of a detections table (docs/detections-format.md): their names, 1-bit PNG encoding, reading,
writing and hard-linking. Every producer (detect, refine-detections, synth's simulated detector) and
consumer (objects, floorplan) goes through here, so the file layout and encoding are declared once."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from pipelines.errors import BadInputError
from pipelines.io.tables.scan import MASKS_DIR

PNG_1BIT = [cv2.IMWRITE_PNG_BILEVEL, 1, cv2.IMWRITE_PNG_COMPRESSION, 1]  # 1-bit masks, fast to encode


def mask_name(frame: int, det: int) -> str:
    """The mask path of a row, relative to its table's folder."""
    return f"{MASKS_DIR}/{frame:06d}_{det:03d}.png"


def read_mask(path: Path, width: int, height: int) -> np.ndarray:
    """A mask PNG as uint8 (H, W), nonzero = object; BadInputError names the file when it is wrong."""
    if not path.is_file():
        raise BadInputError(path, "missing mask file")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise BadInputError(path, "unreadable mask image")
    if img.ndim != 2:
        raise BadInputError(path, f"mask must be single-channel, got {img.shape[2]} channels")
    if img.shape != (height, width):
        raise BadInputError(path, f"mask must be {width}×{height}, got {img.shape[1]}×{img.shape[0]}")
    return img


def link_or_copy(src: Path, dst: Path) -> None:
    """Hard-link src to dst (no bytes copied), or copy it where links are impossible (other device)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def encode_mask(mask: np.ndarray) -> bytes:
    """A uint8 0/255 (H, W) mask as 1-bit PNG bytes (kept in memory until written, a few hundred bytes)."""
    ok, png = cv2.imencode(".png", mask, PNG_1BIT)
    if not ok:
        raise ValueError("PNG encoding of a mask failed")
    return png.tobytes()


def write_mask(path: Path, mask: np.ndarray) -> None:
    """Write a uint8 0/255 (H, W) mask as a 1-bit PNG."""
    if not cv2.imwrite(str(path), mask, PNG_1BIT):
        raise OSError(f"could not write {path}")
