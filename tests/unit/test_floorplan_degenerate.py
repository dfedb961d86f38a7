"""Degenerate wall patches (issue 18 item 2): zero and near-zero residual, collinear and coincident points,
3-point patches, quantized depth at several ranges. Patch fitting and fusion give finite, symmetric,
positive definite covariances or reject the patch; they never raise."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.core.plane_space import (
    DegeneratePlaneError,
    PlaneFit,
    depth_quantization_variance,
    fit_plane_moments,
    is_positive_definite,
    tangent_basis,
)
from pipelines.core.pose_uncertainty import isotropic_pose_covariance
from pipelines.core.se3 import make_T, so3_exp
from pipelines.floorplan.fusion import WallMap, observe
from pipelines.floorplan.patches import Patch, extract_patches
from pipelines.floorplan.wall_points import FramePoints, frame_points
from pipelines.io.images import encode_depth
from tests.unit.test_floorplan_patches import CAMERA, R_LOOK_Y, defaults, wall_depth

KINDS = ("zero", "near_zero", "quantized", "three", "collinear", "coincident")
POSE_COV = isotropic_pose_covariance(0.02, np.radians(1.0))


def quantize(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """Depth as the scan stores and reads it: uint16 at depth_scale, back to float32 metres."""
    return encode_depth(depth_m, depth_scale).astype(np.float32) / np.float32(depth_scale)


def patch_points(kind: str, n: int, z: float, yaw: float, depth_scale: float, rng: np.random.Generator):
    """Camera-frame points of a wall `z` ahead, turned by `yaw` about the camera's y axis, of one kind."""
    normal = np.array([np.sin(yaw), 0.0, -np.cos(yaw)])
    e1, e2 = np.array([np.cos(yaw), 0.0, np.sin(yaw)]), np.array([0.0, 1.0, 0.0])
    centre = np.array([0.0, 0.0, z])
    ab = rng.uniform(-0.5, 0.5, (3 if kind == "three" else n, 2)) * min(z, 2.0)
    if kind == "collinear":
        ab[:, 1] = 0.0
    if kind == "coincident":
        ab[:] = 0.0
    P = centre + ab[:, :1] * e1 + ab[:, 1:] * e2
    if kind == "near_zero":
        P += 1e-9 * rng.standard_normal(P.shape) * normal
    if kind == "quantized":  # along each pixel's ray, depth rounded to the stored step
        P *= (np.round(P[:, 2] * depth_scale) / depth_scale / P[:, 2])[:, None]
    return P


def assert_plane_covariance(fit: PlaneFit) -> None:
    """Finite, symmetric, rank 3: positive definite over (the normal's tangent plane, d), nothing along n."""
    assert np.all(np.isfinite(fit.cov)) and np.array_equal(fit.cov, fit.cov.T)
    t1, t2 = tangent_basis(fit.n)
    basis = np.zeros((4, 3))
    basis[:3, 0], basis[:3, 1], basis[3, 2] = t1, t2, 1.0
    assert is_positive_definite(basis.T @ fit.cov @ basis)
    radial = np.r_[fit.n, 0.0]
    assert abs(radial @ fit.cov @ radial) <= 1e-9 * np.trace(fit.cov)


def assert_fuses(patches: list[Patch], T: np.ndarray) -> None:
    """Each patch becomes an observation with a positive definite fit covariance (or is dropped) and the
    map integrates it."""
    cfg = defaults()
    wall_map = WallMap(cfg)
    for k, patch in enumerate(patches):
        for frame in range(2):
            obs = observe(patch, T, POSE_COV, float(frame), frame, cfg)
            if obs is None:
                continue
            assert is_positive_definite(obs.cov_fit)
            face = wall_map.integrate(obs)
            assert np.all(np.isfinite(face.mean)) and is_positive_definite(face.cov), k


@settings(max_examples=300, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    n=st.integers(3, 400),
    z=st.floats(0.5, 8.0),
    yaw=st.one_of(st.just(0.0), st.floats(-1.2, 1.2)),
    depth_scale=st.sampled_from([1000.0, 5000.0]),
    step_per_m2=st.sampled_from([0.0, 0.0029]),
    seed=st.integers(0, 2**16),
)
def test_fitting_and_fusing_a_degenerate_patch_gives_a_positive_definite_covariance_or_rejects_it(
    kind: str, n: int, z: float, yaw: float, depth_scale: float, step_per_m2: float, seed: int
) -> None:
    P = patch_points(kind, n, z, yaw, depth_scale, np.random.default_rng(seed))
    sensor_var = depth_quantization_variance(P[:, 2], 1.0 / depth_scale, step_per_m2)
    if kind in ("collinear", "coincident"):
        with pytest.raises(DegeneratePlaneError):
            fit_plane_moments(P, sensor_var=sensor_var, sigma_floor=0.0)
        return
    fit = fit_plane_moments(P, sensor_var=sensor_var, sigma_floor=0.0)
    assert fit.sigma >= np.sqrt(sensor_var) > 0.0
    assert_plane_covariance(fit)
    T = make_T(R_LOOK_Y, [0.3, -0.1, 1.2])
    assert_fuses([Patch(fit, P @ T[:3, :3].T)], T)


def test_fewer_than_three_points_are_no_plane() -> None:
    for n in (0, 1, 2):
        with pytest.raises(DegeneratePlaneError):
            fit_plane_moments(np.ones((n, 3)), sensor_var=1e-6)


def test_the_fusion_drops_an_observation_whose_fit_covariance_is_singular() -> None:
    """Without any sensor noise a zero-residual fit has a zero covariance: observe refuses it."""
    P = patch_points("zero", 50, 2.0, 0.0, 1000.0, np.random.default_rng(0))
    fit = fit_plane_moments(P)
    assert fit.sigma == 0.0 and not np.any(fit.cov)
    T = make_T(R_LOOK_Y, [0.0, 0.0, 1.2])
    assert observe(Patch(fit, P @ T[:3, :3].T), T, POSE_COV, 0.0, 0, defaults()) is None


@settings(max_examples=40, deadline=None)
@given(
    z=st.sampled_from([1.0, 2.0, 3.217, 4.4]),
    yaw=st.one_of(st.just(0.0), st.floats(-0.6, 0.6)),
    depth_scale=st.sampled_from([1000.0, 5000.0]),
    noise=st.sampled_from([0.0, 1e-9]),
    step_per_m2=st.sampled_from([0.0, 0.0029]),
)
def test_walls_at_one_quantized_depth_give_patches_with_positive_definite_covariances(
    z: float, yaw: float, depth_scale: float, noise: float, step_per_m2: float
) -> None:
    """The quantized-depth case of issue 18 at several ranges: a flat wall imaged as uint16 depth (at yaw
    0 every pixel reads one value, zero residual), through frame points, patches and fusion."""
    T = make_T(so3_exp([0.0, 0.0, yaw]) @ R_LOOK_Y, [0.2, -0.4, 1.2])
    n_w = np.array([0.0, -1.0, 0.0])
    depth = wall_depth(T, n_w, -(z - 0.4), noise, np.random.default_rng(0))
    depth = quantize(depth, depth_scale)
    cfg = defaults(depth_step_per_m2=step_per_m2)
    fp = frame_points(depth, replace(CAMERA, depth_scale=depth_scale), T[:3, :3], cfg)
    assert fp.depth_step_m == 1.0 / depth_scale
    counts: Counter[str] = Counter()
    patches = extract_patches(fp, T[:3, :3], cfg, masked=False, counts=counts)
    assert len(patches) == 1 and counts["degenerate_patches"] == 0
    for patch in patches:
        assert patch.fit.sigma >= cfg["fit_sigma_floor_m"]
        assert_plane_covariance(patch.fit)
    assert_fuses(patches, T)


@settings(max_examples=40, deadline=None)
@given(
    direction=st.sampled_from(["row", "column", "diagonal"]),
    z=st.floats(1.0, 4.0),
    n=st.integers(40, 120),
)
def test_collinear_wall_samples_are_rejected_and_counted(direction: str, z: float, n: int) -> None:
    """Wall candidates along one line of the wall (a row, a column, a slanted line) determine no plane."""
    s = np.linspace(-0.8, 0.8, n)
    line = {"row": (s, 0.0 * s), "column": (0.0 * s, s), "diagonal": (s, 0.5 * s)}[direction]
    grid = np.full((10, n, 3), np.nan, np.float32)
    grid[5] = np.column_stack([line[0], line[1], np.full(n, z)])
    normals = np.zeros((10, n, 3), np.float32)
    normals[..., 0] = -1.0  # level frame (x along the camera's heading): the wall faces the camera
    wall = np.zeros((10, n), bool)
    wall[5] = True
    fp = FramePoints(grid, normals, wall.copy(), wall, 1e-3)
    counts: Counter[str] = Counter()
    assert extract_patches(fp, R_LOOK_Y, defaults(), masked=True, counts=counts) == []
    assert counts["degenerate_patches"] >= 1
