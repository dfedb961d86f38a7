"""Per-frame wall patches on analytic walls: PPS, fitted-plane covariance, Jacobians."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.core.camera import PinholeCamera
from pipelines.core.plane_space import (
    plane_to_pps,
    pps_depth_behind,
    pps_difference,
    pps_to_plane,
    transform_plane,
    world_pps_jacobians,
)
from pipelines.core.se3 import make_T, perturb_pose, so3_exp
from pipelines.floorplan.floorplan_config import CONFIG
from pipelines.floorplan.patches import extract_patches
from pipelines.floorplan.wall_points import frame_points

CAMERA = PinholeCamera(320, 240, 262.5, 262.5, 159.5, 119.5, 1000.0)
# Camera at 1.2 m looking along world +y: camera z → world y, camera y → world −z.
R_LOOK_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def defaults(**kw: object) -> dict:
    return {**{k: p.default for k, p in CONFIG.items()}, **kw}


def wall_depth(
    T: np.ndarray, n_w: np.ndarray, d_w: float, noise: float, rng: np.random.Generator
) -> np.ndarray:
    """Depth image of the world plane n_w·x = d_w seen from T_world_cam (rays with z = 1)."""
    Tinv = np.linalg.inv(T)
    n_c, d_c = transform_plane(Tinv, n_w, d_w)
    rays = CAMERA.rays()
    z = d_c / (rays @ n_c)
    z = np.where(z > 0, z, 0.0) + noise * rng.standard_normal(z.shape)
    return z.astype(np.float32)


def test_patch_of_an_analytic_wall_has_its_pps_and_a_covariance_that_shrinks_with_points() -> None:
    rng = np.random.default_rng(0)
    T = make_T(so3_exp([0.0, 0.0, 0.3]) @ R_LOOK_Y, [0.5, -0.2, 1.2])
    n_w, d_w = np.array([0.0, -1.0, 0.0]), -2.5  # the wall y = 2.5, facing the camera
    depth = wall_depth(T, n_w, d_w, 0.005, rng)
    traces = []
    for width in (80, 160):
        cfg = defaults(sample_width=width)
        fp = frame_points(depth, CAMERA, T[:3, :3], cfg)
        patches = extract_patches(fp, T[:3, :3], cfg, masked=False)
        assert len(patches) == 1
        fit = patches[0].fit
        pps, A, _ = world_pps_jacobians(T, fit.n, fit.d)
        delta = pps_difference(pps, plane_to_pps(n_w, d_w))
        assert np.degrees(abs(delta[1])) < 0.3 and abs(delta[2]) < 0.01
        traces.append(np.trace(A @ fit.cov @ A.T))
    assert traces[1] < 0.5 * traces[0]  # 4× the points: about a quarter of the variance


def test_furniture_sized_patches_are_rejected_without_a_mask() -> None:
    rng = np.random.default_rng(1)
    T = make_T(R_LOOK_Y, [0.0, 0.0, 1.2])
    depth = wall_depth(T, np.array([0.0, -1.0, 0.0]), -2.0, 0.002, rng)
    depth[:, :140] = 0.0
    depth[:, 180:] = 0.0  # a 40-pixel (≈ 0.3 m) wide strip
    cfg = defaults()
    assert extract_patches(frame_points(depth, CAMERA, T[:3, :3], cfg), T[:3, :3], cfg, masked=False) == []
    assert len(extract_patches(frame_points(depth, CAMERA, T[:3, :3], cfg), T[:3, :3], cfg, masked=True)) == 1


def test_world_pps_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(2)
    T = make_T(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    n_c = rng.normal(size=3)
    n_c /= np.linalg.norm(n_c)
    d_c = -1.7
    pps, A, B = world_pps_jacobians(T, n_c, d_c)
    eps = 1e-6
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = eps
        n_w, d_w = transform_plane(perturb_pose(T, xi), n_c, d_c)
        num = pps_difference(plane_to_pps(n_w, d_w), pps) / eps
        assert np.allclose(num, B[:, k], atol=1e-5)
    for k in range(4):
        x = np.r_[n_c, d_c]
        x[k] += eps
        n_w, d_w = transform_plane(T, x[:3], x[3])
        num = pps_difference(plane_to_pps(n_w, d_w), pps) / eps
        assert np.allclose(num, A[:, k], atol=1e-5)


def test_depth_behind_a_plane_and_its_variance_match_finite_differences_and_monte_carlo() -> None:
    pps = np.array([np.pi / 2 - 0.01, 3.1, 1.3])
    cov = np.diag([1e-5, 4e-4, 1e-4])
    p = np.array([-1.5, 0.4, 1.1])
    t, var = pps_depth_behind(pps, cov, p)
    n, d = pps_to_plane(pps)
    assert t == pytest.approx(d - n @ p)
    samples = np.random.default_rng(3).multivariate_normal(pps, cov, 20000)
    ns, ds = pps_to_plane(samples)
    assert np.var(ds - ns @ p) == pytest.approx(var, rel=0.05)


def test_fit_plane_moments_equals_fit_plane_far_from_the_origin() -> None:
    from pipelines.core.plane_space import fit_plane, fit_plane_moments

    rng = np.random.default_rng(3)
    X = rng.normal(size=(400, 3)) * [1.5, 0.01, 1.0] + [0.4, 3.5, 1.2]  # a wall 3.5 m away, 1 cm noise
    for kw in ({}, {"noise_sigma": 0.004}):
        a, b = fit_plane(X, **kw), fit_plane_moments(X, **kw)
        assert np.allclose(a.n, b.n, atol=1e-12) and a.d == pytest.approx(b.d, abs=1e-12)
        assert a.sigma == pytest.approx(b.sigma, rel=1e-9)
        assert np.allclose(a.cov, b.cov, rtol=1e-6, atol=1e-14)


def door_view(gap_depth: float, gap_m: float = 0.65, jamb_m: float = 0.13) -> np.ndarray:
    """Depth from 1.2 m high, 2 m in front of the wall y = 2, of a door `gap_m` wide (x = ±gap_m/2, up to the
    top of the view: its lintel out of sight) between two jambs `jamb_m` wide; through the gap the depth
    is `gap_depth`, beside the jambs nothing valid."""
    x = (np.arange(CAMERA.width) - CAMERA.cx) / CAMERA.fx * 2.0  # wall x of each column
    row = np.where(np.abs(x) < gap_m / 2, gap_depth, 0.0)
    row = np.where((np.abs(x) >= gap_m / 2) & (np.abs(x) < gap_m / 2 + jamb_m), 2.0, row)
    return np.tile(row, (CAMERA.height, 1)).astype(np.float32)


def jamb_patches(depth: np.ndarray) -> list:
    """The frame's patches on the wall y = 2 (the plane of the jambs), geometry only."""
    T = make_T(R_LOOK_Y, [0.0, 0.0, 1.2])
    cfg = defaults(sample_width=CAMERA.width)  # every pixel: 0.76 cm at 2 m, the jamb's edges cost little
    patches = extract_patches(frame_points(depth, CAMERA, T[:3, :3], cfg), T[:3, :3], cfg, masked=False)
    return [p for p in patches if abs(p.points_grav[:, 1].mean() - 2.0) < 0.05]


def test_the_narrow_jambs_of_a_door_seen_through_are_patches() -> None:
    # 13 cm jambs (the normals lose 1 cm of wall at the outer edge, 2 cm at the depth jump: 10 cm of wall
    # samples each, under min_patch_width_m) beside a 0.65 m gap showing the closet's back wall 1.5 m
    # behind: both kept
    patches = jamb_patches(door_view(3.5))
    widths = [np.ptp(p.points_grav[:, 0]) for p in patches]
    xs = sorted(p.points_grav[:, 0].mean() for p in patches)
    assert len(patches) == 2 and xs[0] < -0.325 < 0.325 < xs[1]
    assert all(0.08 < w < 0.11 for w in widths)


@pytest.mark.parametrize(
    "gap_depth, gap_m",
    [(1.5, 0.65), (0.0, 0.65), (3.5, 1.6)],
    ids=["occluder-in-the-gap", "nothing-seen-in-the-gap", "gap-wider-than-a-door"],
)
def test_narrow_pieces_without_a_see_through_door_gap_are_dropped(gap_depth: float, gap_m: float) -> None:
    assert jamb_patches(door_view(gap_depth, gap_m)) == []
