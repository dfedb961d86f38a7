"""A Kinect-like depth sensor model applied to exact rendered z-depth.

Axial noise σ(z) = depth_sigma_m + 0.0019·(z − 0.4)² (Nguyen, Izadi & Lovell 2012, Kinect v1);
quantization of the structured-light disparity d = f·b / z in steps of `disparity_step` pixels
(f = 525 px, b = 7.5 cm: the native sensor, whatever the rendered resolution), which makes the
depth steps grow as z²; dropouts at depth discontinuities, at grazing incidence and as speckle;
and the valid range [depth_min_m, depth_max_m]. Invalid pixels are 0.
"""

from __future__ import annotations

import cv2
import numpy as np

_FOCAL_BASELINE = 525.0 * 0.075  # px · m
_EDGE_RELATIVE = 0.05  # a jump of 5 % of the depth inside a 3×3 window is an edge


def sensor_depth(
    depth: np.ndarray, cos_incidence: np.ndarray, config: dict, rng: np.random.Generator
) -> np.ndarray:
    """float32 sensor depth (m, 0 invalid) from exact z-depth; exact within range when depth_noise is off."""
    z = depth.astype(np.float32)
    valid = (z >= config["depth_min_m"]) & (z <= config["depth_max_m"])
    if not config["depth_noise"]:
        return np.where(valid, z, 0).astype(np.float32)
    sigma = config["depth_sigma_m"] + 0.0019 * np.maximum(z - 0.4, 0) ** 2
    noisy = z + sigma * rng.standard_normal(z.shape, dtype=np.float32)
    step = config["disparity_step"]
    disparity = np.round(_FOCAL_BASELINE / np.maximum(noisy, 1e-3) / step) * step
    noisy = _FOCAL_BASELINE / np.maximum(disparity, step)
    kernel = np.ones((3, 3), np.uint8)
    jump = cv2.dilate(z, kernel) - cv2.erode(z, kernel)
    edge = jump > _EDGE_RELATIVE * z
    u = rng.random(z.shape, dtype=np.float32)
    drop = (edge & (u < config["edge_dropout"])) | (u > 1 - config["speckle_dropout"])
    drop |= cos_incidence < np.cos(np.radians(config["grazing_deg"]))
    return np.where(valid & ~drop, noisy, 0).astype(np.float32)
