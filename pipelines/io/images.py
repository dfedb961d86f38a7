"""Decoding and encoding the scan's images with OpenCV (which releases the GIL, so threads overlap)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pipelines.errors import BadInputError

# A JPEG ends with the EOI marker (FF D9), possibly followed by padding. libjpeg decodes a truncated
# file with a warning only, so the marker is looked for in the last bytes before decoding.
_JPEG_SOI = b"\xff\xd8"
_JPEG_EOI = b"\xff\xd9"
_JPEG_TAIL_BYTES = 1024


def _decode(path: Path, flags: int, what: str) -> np.ndarray:
    """Read and decode one image file; missing, unreadable, truncated or garbage files are bad input."""
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise BadInputError(path, "missing") from None
    except OSError as exc:
        raise BadInputError(path, f"unreadable ({exc.strerror or exc})") from None
    head = data[:2].tobytes()
    truncated = head == _JPEG_SOI and _JPEG_EOI not in data[-_JPEG_TAIL_BYTES:].tobytes()
    img = None if truncated or data.size == 0 else cv2.imdecode(data, flags)
    if img is None:
        raise BadInputError(path, f"unreadable or truncated {what}")
    return img


def _check_size(path: Path, img: np.ndarray, size: tuple[int, int] | None, what: str) -> None:
    if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
        raise BadInputError(
            path, f"{what} is {img.shape[1]}×{img.shape[0]}, the camera is {size[0]}×{size[1]}"
        )


def read_rgb(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """uint8 (H, W, 3) RGB image; `size` = (width, height) it must have."""
    img = _decode(path, cv2.IMREAD_COLOR, "image")
    _check_size(path, img, size, "image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB, dst=img)


def read_depth_raw(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """The uint16 (H, W) depth PNG exactly as stored; 8-bit, colour or wrong-size images are rejected."""
    img = _decode(path, cv2.IMREAD_UNCHANGED, "depth image")
    if img.ndim != 2:
        raise BadInputError(path, f"depth must be single-channel, got {img.shape[2]} channels")
    if img.dtype != np.uint16:
        raise BadInputError(path, f"depth must be 16-bit, got {img.dtype}")
    _check_size(path, img, size, "depth")
    return img


def read_depth(path: Path, depth_scale: float, size: tuple[int, int] | None = None) -> np.ndarray:
    """float32 (H, W) depth in metres, 0 where invalid."""
    return np.multiply(read_depth_raw(path, size), np.float32(1.0 / depth_scale), dtype=np.float32)


def write_rgb(path: Path, rgb: np.ndarray, jpeg_quality: int = 95) -> None:
    """Write an RGB image; the format follows the suffix (.jpg or .png)."""
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality] if path.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(path), bgr, params):
        raise OSError(f"{path}: could not write image")


def encode_depth(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """Metres (0/NaN invalid) to the uint16 on-disk encoding; out-of-range values become invalid."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0) * depth_scale
    d = np.where((d > 0) & (d < 65535), np.rint(d), 0)
    return d.astype(np.uint16)


def write_depth(path: Path, depth_m: np.ndarray, depth_scale: float) -> None:
    """Write a metric depth image as a uint16 PNG with the scan's depth_scale."""
    if not cv2.imwrite(str(path), encode_depth(depth_m, depth_scale)):
        raise OSError(f"{path}: could not write depth image")
