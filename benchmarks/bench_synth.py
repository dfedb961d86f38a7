"""`make bench`: synthetic rendering speed at 640×480 (depth, instance/stuff/element masks, RGB, sensor
noise) against the ray-casting floor: Open3D `cast_rays` alone on the same scene and rays, in the same
run. Each timing is the median of REPEATS passes over the same poses; the load average is reported
because these machines are shared (absolute numbers move with it, the ratio much less)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import open3d as o3d

from pipelines.io.config import resolve_config
from pipelines.synth.procedural import generate_layout
from pipelines.synth.render import Renderer, world_rays
from pipelines.synth.scene import build_scene
from pipelines.synth.sensor import sensor_depth
from pipelines.synth.synth_config import PRESETS, SPEC
from pipelines.synth.synth_stage import camera_for
from pipelines.synth.trajectory import plan_trajectory

FRAMES = 30
REPEATS = 5
TARGET_FPS = 20.0


def _per_frame_ms(stages: dict[str, tuple[Callable[[Any], object], Sequence[Any]]]) -> dict[str, float]:
    """Per stage, the median over REPEATS passes of the mean time per item (ms); the stages take turns
    within each pass, so a change of the machine's load hits them alike."""
    times: dict[str, list[float]] = {name: [] for name in stages}
    for _ in range(REPEATS):
        for name, (fn, items) in stages.items():
            t0 = time.perf_counter()
            for item in items:
                fn(item)
            times[name].append((time.perf_counter() - t0) / len(items))
    return {name: 1e3 * float(np.median(t)) for name, t in times.items()}


def run() -> dict:
    cfg = resolve_config(SPEC, PRESETS, "home3", overrides=[f"frames={FRAMES}"])
    layout = generate_layout(cfg, 0)
    mesh = build_scene(layout)
    renderer = Renderer(mesh, camera_for(cfg))
    poses = plan_trajectory(layout, cfg, 0).T_world_cam
    buffer = np.empty((len(renderer.directions), 6), np.float32)
    prebuilt = [o3d.core.Tensor(world_rays(renderer.directions, T)) for T in poses]
    rng = np.random.default_rng(0)
    frame = renderer.render(poses[0])  # warm-up: the BVH is built on the first query
    load_before = os.getloadavg()[0]
    ms = _per_frame_ms(
        {
            "rays": (lambda T: world_rays(renderer.directions, T, buffer), poses),
            "cast_rays": (renderer.scene.cast_rays, prebuilt),
            "render": (renderer.render, poses),
            "sensor_noise": (lambda T: sensor_depth(frame.depth, frame.cos_incidence, cfg, rng), poses),
        }
    )
    load_after = os.getloadavg()[0]
    total_ms = ms["render"] + ms["sensor_noise"]
    return {
        "name": "synth_render",
        "resolution": f"{renderer.camera.width}x{renderer.camera.height}",
        "triangles": len(mesh.triangles),
        "frames": FRAMES,
        "repeats": REPEATS,
        "cpus": os.cpu_count(),
        "load_average": {"before": load_before, "after": load_after},
        "ms_per_frame": {
            "rays": ms["rays"],
            "cast_rays": ms["cast_rays"],
            "shading_and_masks": ms["render"] - ms["rays"] - ms["cast_rays"],
            "sensor_noise": ms["sensor_noise"],
            "total": total_ms,
        },
        "fps": 1e3 / total_ms,
        "cast_rays_fps": 1e3 / ms["cast_rays"],
        "ratio_to_cast_rays": ms["cast_rays"] / total_ms,
        "target_fps": TARGET_FPS,
        "target_met": 1e3 / total_ms >= TARGET_FPS,
        "target_reachable_here": 1e3 / ms["cast_rays"] >= TARGET_FPS,
    }


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k:22s} {v}")
