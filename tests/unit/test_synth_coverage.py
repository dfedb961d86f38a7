"""Coverage planning: the cheap check is a lower bound of what the scan sees, the tilt sweep shows the
ceiling, the occlusion test of the furnisher, and the keys table of docs/synth.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipelines.core.camera import PinholeCamera
from pipelines.io.config import resolve_config
from pipelines.synth.coverage import CoverageCheck, plan_coverage
from pipelines.synth.ground_truth import Visibility
from pipelines.synth.procedural import _segments_blocked, generate_layout
from pipelines.synth.render import Renderer
from pipelines.synth.scene import STUFF_CEILING, build_scene
from pipelines.synth.synth_config import PRESETS, SPEC, keys_table
from pipelines.synth.trajectory import plan_trajectory

CAMERA = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5).scaled(80, 60)


@pytest.fixture(scope="module")
def home() -> tuple:
    cfg = resolve_config(SPEC, PRESETS, "home3", overrides=["width=80", "height=60"])
    layout = generate_layout(cfg, 1)
    mesh = build_scene(layout, 1)
    return cfg, layout, mesh, Renderer(mesh, CAMERA, 1)


def test_check_is_a_lower_bound_of_the_render(home: tuple) -> None:
    """Whatever the coarse check sees, the rendered frames see; and the planned drive sees everything."""
    cfg, layout, mesh, renderer = home
    traj, unseen = plan_coverage(layout, renderer, cfg, 1)
    assert unseen == {}
    check = CoverageCheck(renderer, cfg)
    poses = traj.T_world_cam[::3]
    seen, openings = check.seen(poses)
    visibility = Visibility(mesh)
    for T in poses:
        frame = renderer.render(T)
        visibility.add(frame.element, renderer.openings_seen(T, frame.depth))
    assert (visibility.pixels[seen] > 0).all()
    assert openings <= set(visibility.opening_frames)
    assert seen.mean() > 0.5


def test_tilt_sweep_shows_the_ceiling(home: tuple) -> None:
    """Without any coverage look, the ceiling is in view in a good share of the drive's frames (the
    old −10° ± 10° tilt: about a fifth, and never in some rooms)."""
    cfg, layout, _, renderer = home
    traj = plan_trajectory(layout, cfg, 1)
    with_ceiling = [(renderer.render(T).stuff == STUFF_CEILING).any() for T in traj.T_world_cam[::2]]
    assert np.mean(with_ceiling) > 0.33


def test_segments_blocked_matches_point_sampling() -> None:
    rng = np.random.default_rng(0)
    centres, sizes = rng.uniform(-1, 1, (4, 3)), rng.uniform(0.2, 0.8, (4, 3))
    yaws = rng.uniform(-np.pi, np.pi, 4)
    start, end = rng.uniform(-2, 2, (200, 3)), rng.uniform(-2, 2, (200, 3))
    got = _segments_blocked(start, end, centres, sizes, yaws)
    s = np.linspace(0, 1, 2001)[None, :, None]
    pts = start[:, None] + s * (end - start)[:, None]  # (200, 2001, 3)
    for b in range(4):
        c, si = np.cos(yaws[b]), np.sin(yaws[b])
        p = pts - centres[b]
        local = np.stack([c * p[..., 0] + si * p[..., 1], -si * p[..., 0] + c * p[..., 1], p[..., 2]], -1)
        inside = (np.abs(local) < sizes[b] / 2 - 1e-3).all(-1).any(1)
        assert (got[:, b] == inside).mean() > 0.99  # sampling misses only grazing segments


def test_docs_hold_the_keys_table() -> None:
    docs = Path(__file__).parents[2] / "docs" / "synth.md"
    assert keys_table() in docs.read_text()
