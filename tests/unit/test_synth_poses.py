"""Pose noise: errors consistent with the stored covariance (NEES ≈ 6), exact poses, growing drift."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.core.pose_uncertainty import nees
from pipelines.io.config import resolve_config
from pipelines.synth.pose_noise import noisy_poses
from pipelines.synth.procedural import generate_layout
from pipelines.synth.synth_config import PRESETS, SPEC
from pipelines.synth.trajectory import plan_trajectory


@pytest.fixture(scope="module")
def drive() -> tuple:
    cfg = resolve_config(SPEC, PRESETS, "tiny", overrides=["frames=100"])
    layout = generate_layout(cfg, 0)
    return cfg, plan_trajectory(layout, cfg, 0)


@pytest.mark.parametrize("model", ["amcl-like", "drifting"])
def test_nees_matches_the_covariance(drive: tuple, model: str) -> None:
    """Mean NEES over 40 independent runs of 100 poses (errors within a run are correlated)."""
    cfg, traj = drive
    cfg = {**cfg, "poses": model}
    values = []
    for seed in range(40):
        T, cov = noisy_poses(traj, cfg, seed)
        values.append(nees(T, traj.T_world_cam, cov))
    assert np.mean(np.concatenate(values)) == pytest.approx(6.0, rel=0.1)


def test_exact_poses(drive: tuple) -> None:
    cfg, traj = drive
    T, cov = noisy_poses(traj, {**cfg, "poses": "exact"}, 0)
    assert cov is None and np.array_equal(T, traj.T_world_cam)


def test_drift_grows_and_amcl_is_planar(drive: tuple) -> None:
    cfg, traj = drive
    _, cov = noisy_poses(traj, {**cfg, "poses": "drifting"}, 0)
    trace = np.trace(cov, axis1=1, axis2=2)
    assert (np.diff(trace) >= -1e-12).all() and trace[-1] > 5 * trace[0]
    _, cov = noisy_poses(traj, {**cfg, "poses": "amcl-like"}, 0)
    # yaw dominates rotation; x, y dominate translation (z and tilt only from the mount)
    assert (cov[:, 5, 5] > 10 * cov[:, 3, 3]).all() and (cov[:, 0, 0] > 10 * cov[:, 2, 2]).all()


def test_trajectory_is_smooth_and_at_camera_height(drive: tuple) -> None:
    cfg, traj = drive
    z = traj.T_world_cam[:, 2, 3]
    assert np.allclose(z, cfg["camera_height"]) and 0.8 <= cfg["camera_height"] <= 1.5
    step = np.linalg.norm(np.diff(traj.T_world_cam[:, :3, 3], axis=0), axis=1)
    dt = np.diff(traj.timestamps)
    assert (step / dt <= cfg["speed"] * 1.5 + 0.2).all()
