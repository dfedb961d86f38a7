"""Rendering a scene mesh with Open3D's RaycastingScene: z-depth, instance and stuff ids, textured RGB.

All rays of a frame go to one `cast_rays` call; everything after it is numpy over the hit pixels.
Rays have camera-frame z = 1, so the hit distance is the z-depth itself. Colour is the element's
albedo times the noise texture (evaluated at the hit point, see textures.py) times Lambert shading
from a fixed sky light and a head light. Pixels without a hit (through windows and open doors to the
outside) have depth 0 and a sky colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from pipelines.core.camera import PinholeCamera
from pipelines.synth.scene import STUFF_NONE, SceneMesh
from pipelines.synth.textures import NoiseTexture

_SKY = np.array([190, 210, 235], np.uint8)
_SUN = np.array([0.3, 0.5, 0.81], np.float32) / np.linalg.norm([0.3, 0.5, 0.81])


@dataclass
class RenderedFrame:
    """One view: depth float32 (m, 0 = no hit), instance int32 (0 = no object), stuff uint8 (STUFF_*),
    element int32 (index into SceneMesh element arrays, −1 = no hit), rgb uint8, cos_incidence float32."""

    depth: np.ndarray
    instance: np.ndarray
    stuff: np.ndarray
    element: np.ndarray
    rgb: np.ndarray
    cos_incidence: np.ndarray


def _scene(vertices: np.ndarray, triangles: np.ndarray) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(triangles))
    return scene


class Renderer:
    """Renders one scene from any pose; holds the ray-casting acceleration structure and the texture."""

    def __init__(self, mesh: SceneMesh, camera: PinholeCamera, seed: int = 0):
        self.mesh = mesh
        self.camera = camera
        self.scene = _scene(mesh.vertices, mesh.triangles)
        self.openings = _scene(mesh.opening_vertices, mesh.opening_triangles) if len(mesh.opening_ids) else None
        self.rays_cam = camera.rays().reshape(-1, 3).astype(np.float32)
        self.texture = NoiseTexture(seed)
        self._pixel_angle = np.float32(1.0 / camera.fx)

    def rays(self, T_world_cam: np.ndarray, stride: int = 1) -> np.ndarray:
        """(N, 6) float32 world rays [origin, direction] of every stride-th pixel (row-major)."""
        d = self.rays_cam.reshape(self.camera.height, self.camera.width, 3)[::stride, ::stride].reshape(-1, 3)
        d = d @ T_world_cam[:3, :3].T.astype(np.float32)
        o = np.broadcast_to(T_world_cam[:3, 3].astype(np.float32), d.shape)
        return np.concatenate([o, d], axis=1)

    def render(self, T_world_cam: np.ndarray) -> RenderedFrame:
        h, w = self.camera.height, self.camera.width
        rays = self.rays(T_world_cam)
        hit_info = self.scene.cast_rays(o3d.core.Tensor(rays))
        t = hit_info["t_hit"].numpy()
        hit = np.isfinite(t)
        idx = np.flatnonzero(hit)
        tri = hit_info["primitive_ids"].numpy()[idx].astype(np.int64)
        normals = hit_info["primitive_normals"].numpy()[idx]
        th = t[idx]
        d = rays[idx, 3:]
        elem = self.mesh.tri_element[tri]
        cos_i = np.abs(np.einsum("ij,ij->i", normals, d)) / np.linalg.norm(d, axis=1)
        rgb = np.empty((h * w, 3), np.uint8)
        rgb[:] = _SKY
        rgb[idx] = self._shade(rays[idx, :3] + th[:, None] * d, th, tri, elem, normals, d, cos_i)
        element = np.full(h * w, -1, np.int32)
        element[idx] = elem
        depth = np.where(hit, t, 0).astype(np.float32)
        cos_full = np.zeros(h * w, np.float32)
        cos_full[idx] = cos_i
        inst = np.zeros(h * w, np.int32)
        inst[idx] = self.mesh.instance[elem]
        stuff = np.full(h * w, STUFF_NONE, np.uint8)
        stuff[idx] = self.mesh.stuff[elem]
        return RenderedFrame(depth.reshape(h, w), inst.reshape(h, w), stuff.reshape(h, w),
                             element.reshape(h, w), rgb.reshape(h, w, 3), cos_full.reshape(h, w))

    def _shade(self, p: np.ndarray, t: np.ndarray, tri: np.ndarray, elem: np.ndarray, normals: np.ndarray,
               d: np.ndarray, cos_i: np.ndarray) -> np.ndarray:
        m = self.mesh
        u = np.einsum("ij,ij->i", p, m.tri_u[tri]) + m.tri_offset[tri, 0]
        v = np.einsum("ij,ij->i", p, m.tri_v[tri]) + m.tri_offset[tri, 1]
        footprint = t * self._pixel_angle / np.maximum(cos_i, 0.25) / np.float32(0.01)
        tex = self.texture.sample(u, v, footprint)
        facing = np.where(np.einsum("ij,ij->i", normals, d) > 0, -1.0, 1.0).astype(np.float32)
        sun = np.clip((normals @ _SUN) * facing, 0, 1)
        shade = 0.3 + 0.35 * sun + 0.45 * cos_i
        colour = m.albedo[elem] * ((0.25 + 0.75 * tex) * shade)[:, None]
        return np.clip(colour * 255, 0, 255).astype(np.uint8)

    def openings_seen(self, T_world_cam: np.ndarray, depth: np.ndarray, stride: int = 4) -> np.ndarray:
        """Opening ids whose hole is crossed by some stride-th pixel's ray before it hits a surface."""
        if self.openings is None:
            return np.zeros(0, np.int32)
        hit = self.openings.cast_rays(o3d.core.Tensor(self.rays(T_world_cam, stride)))
        t = hit["t_hit"].numpy()
        surface = depth[::stride, ::stride].reshape(-1)
        through = np.isfinite(t) & ((surface == 0) | (t < surface + 1e-3))
        return np.unique(self.mesh.opening_ids[hit["primitive_ids"].numpy()[through].astype(np.int64)])
