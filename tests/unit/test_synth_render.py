"""Renderer and sensor: depth on the surfaces, masks inside their boxes, texture keypoints, noise model."""

from __future__ import annotations

import cv2
import numpy as np
import open3d as o3d
import pytest

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import transform_points
from pipelines.io.config import resolve_config
from pipelines.synth.procedural import generate_layout
from pipelines.synth.render import Renderer
from pipelines.synth.scene import STUFF_NONE, build_scene, triangulate_polygon
from pipelines.synth.sensor import sensor_depth
from pipelines.synth.synth_config import PRESETS, SPEC
from pipelines.synth.trajectory import plan_trajectory

KINECT = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)


@pytest.fixture(scope="module")
def home() -> tuple:
    cfg = resolve_config(SPEC, PRESETS, "home3", overrides=["frames=12"])
    layout = generate_layout(cfg, 1)
    return cfg, layout, build_scene(layout), plan_trajectory(layout, cfg, 1)


def _world_points(camera: PinholeCamera, T: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts, pix = camera.depth_to_points(depth)
    return transform_points(T, pts), pix


def test_noise_free_depth_lies_on_the_surfaces(home: tuple) -> None:
    cfg, _, mesh, traj = home
    camera = KINECT.scaled(160, 120)
    renderer = Renderer(mesh, camera)
    scene = o3d.t.geometry.RaycastingScene()  # an independent distance query on the same triangles
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles))
    errors = []
    for T in traj.T_world_cam[::3]:
        frame = renderer.render(T)
        depth = sensor_depth(frame.depth, frame.cos_incidence, {**cfg, "depth_noise": False}, None)
        pts, _ = _world_points(camera, T, depth)
        errors.append(scene.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy())
    assert np.median(np.concatenate(errors)) < 1e-3


def test_instance_pixels_lie_in_their_boxes(home: tuple) -> None:
    _, layout, mesh, traj = home
    camera = KINECT.scaled(160, 120)
    renderer = Renderer(mesh, camera)
    objects = {o.instance: o for o in layout.objects}
    inside, total = 0, 0
    for T in traj.T_world_cam[::2]:
        frame = renderer.render(T)
        pts, pix = _world_points(camera, T, frame.depth)
        inst = frame.instance[pix[:, 0], pix[:, 1]]
        assert ((inst > 0) == (frame.stuff[pix[:, 0], pix[:, 1]] == STUFF_NONE)).all()
        for i in np.unique(inst[inst > 0]):
            o = objects[int(i)]
            p = pts[inst == i] - o.centre
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            local = np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]])
            inside += int((np.abs(local) <= np.asarray(o.size) / 2 + 0.01).all(axis=1).sum())
            total += len(p)
    assert total > 100 and inside / total > 0.999


def test_sift_finds_thousands_of_keypoints(home: tuple) -> None:
    _, _, mesh, traj = home
    renderer = Renderer(mesh, KINECT)
    sift = cv2.SIFT_create()
    counts = [
        len(sift.detect(cv2.cvtColor(renderer.render(T).rgb, cv2.COLOR_RGB2GRAY)))
        for T in traj.T_world_cam[1::4]
    ]
    assert np.mean(counts) >= 1000, counts


def test_kinect_noise_grows_with_square_of_depth() -> None:
    cfg = {**{k: p.default for k, p in SPEC.items()}, "edge_dropout": 0.0, "speckle_dropout": 0.0}
    rng = np.random.default_rng(0)
    stds = []
    for z in (1.0, 3.0):
        d = sensor_depth(np.full((200, 200), z, np.float32), np.ones((200, 200), np.float32), cfg, rng)
        stds.append(float(d.std()))
    expected = [cfg["depth_sigma_m"] + 0.0019 * (z - 0.4) ** 2 for z in (1.0, 3.0)]
    assert stds[1] / stds[0] == pytest.approx(expected[1] / expected[0], rel=0.35)
    far = sensor_depth(np.full((4, 4), 9.0, np.float32), np.ones((4, 4), np.float32), cfg, rng)
    assert (far == 0).all()  # beyond the maximum range


def test_triangulate_non_convex_polygon() -> None:
    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    tri = triangulate_polygon(L)
    a, b, c = L[tri[:, 0]], L[tri[:, 1]], L[tri[:, 2]]
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]).sum()
    assert len(tri) == 4 and area == pytest.approx(3.0)
