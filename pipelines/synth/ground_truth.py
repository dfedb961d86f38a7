"""Ground truth of a synthetic scan, in gt/: every file through its declaration in
pipelines/io/tables/gt.py (names and schemas; docs/ground-truth.md describes them), in the world frame
(world_frame.py: the layout, poses and surface samples are moved from the layout's own frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from pipelines.io.tables import gt
from pipelines.synth.layout import Layout
from pipelines.synth.scene import KIND_NAMES, STUFF_NONE, SceneMesh
from pipelines.synth.world_frame import WorldFrame


class Visibility:
    """Pixels seen per element and frames in which each opening was looked through, over a scan."""

    def __init__(self, mesh: SceneMesh):
        self.mesh = mesh
        self.pixels = np.zeros(len(mesh.stuff), np.int64)
        self.opening_frames: dict[int, int] = {}

    def add(self, element: np.ndarray, openings: np.ndarray) -> None:
        self.pixels += np.bincount(element[element >= 0], minlength=len(self.pixels))
        for o in openings.tolist():
            self.opening_frames[o] = self.opening_frames.get(o, 0) + 1

    def to_json(self) -> dict:
        out: dict = {name + "s": {} for name in KIND_NAMES.values()}
        for e, px in enumerate(self.pixels.tolist()):
            out[KIND_NAMES[int(self.mesh.stuff[e])] + "s"][str(int(self.mesh.ref[e]))] = px
        out["openings"] = {
            str(int(i)): self.opening_frames.get(int(i), 0) for i in self.mesh.opening_ids[::2]
        }
        return out


def write_ground_truth(
    scan: Path,
    layout: Layout,
    mesh: SceneMesh,
    timestamps: np.ndarray,
    poses: np.ndarray,
    visibility: Visibility,
    session: int,
    points_per_m2: float,
    seed: int,
    world: WorldFrame,
) -> None:
    """Write every gt/ file of one session into the scan folder `scan`; `layout`, `mesh` and `poses`
    are in the layout's frame, the files in the world frame of `world`."""
    layout, poses = world.layout(layout), world.poses(poses)
    gt.FLOORPLAN_JSON.write(layout.to_json(objects=False), scan)
    gt.LAYOUT_JSON.write(layout.to_json(), scan)
    category = {r.id: r.category for r in layout.rooms}
    rows = [
        {
            "instance": o.instance,
            "label": o.label,
            "in_label_set": o.in_label_set,
            "centre": list(o.centre),
            "size": list(o.size),
            "yaw": o.yaw,
            "room": o.room,
            "room_category": category.get(o.room),
            "shape": o.shape if o.mesh is None else "mesh",
            "distractor": o.distractor,
            "session": session,
        }
        for o in layout.objects
    ]
    gt.OBJECTS.write(rows, scan)
    places = [
        {"id": r.id, "category": r.category, "polygon": [list(p) for p in r.polygon]} for r in layout.rooms
    ]
    gt.PLACES_JSON.write({"places": places}, scan)
    traj = [
        {"frame": i, "timestamp": float(t), "T_world_cam": T.reshape(16).tolist()}
        for i, (t, T) in enumerate(zip(timestamps, poses, strict=True))
    ]
    gt.TRAJECTORY.write(traj, scan)
    gt.VISIBILITY_JSON.write(visibility.to_json(), scan)
    points, tri = sample_surface(mesh, points_per_m2, np.random.default_rng(seed))
    elem = mesh.tri_element[tri]
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(world.points(points).astype(np.float32)))
    cloud.point["instance"] = o3d.core.Tensor(mesh.instance[elem][:, None].astype(np.int32))
    cloud.point["stuff"] = o3d.core.Tensor(mesh.stuff[elem][:, None].astype(np.uint8))
    o3d.t.io.write_point_cloud(str(gt.INSTANCES_PLY.path(scan)), cloud)


def sample_surface(
    mesh: SceneMesh, per_m2: float, rng: np.random.Generator, min_per_object: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform points on the mesh (N, 3) and their triangles; every object gets ≥ min_per_object points."""
    V = mesh.vertices.astype(np.float64)
    a, b, c = (V[mesh.triangles[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    elem = mesh.tri_element
    elem_area = np.bincount(elem, weights=area, minlength=len(mesh.stuff))
    density = np.full(len(mesh.stuff), per_m2)
    obj = mesh.stuff == STUFF_NONE
    density[obj] = np.maximum(per_m2, min_per_object / np.maximum(elem_area[obj], 1e-9))
    counts = rng.poisson(area * density[elem])
    tri = np.repeat(np.arange(len(area)), counts)
    r1, r2 = np.sqrt(rng.random(len(tri)))[:, None], rng.random(len(tri))[:, None]
    points = (1 - r1) * a[tri] + r1 * (1 - r2) * b[tri] + r1 * r2 * c[tri]
    return points, tri
