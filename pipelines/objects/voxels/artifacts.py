"""The voxels backend's own files, next to the shared ones (pipelines/objects/artifacts.py):
objects.parquet gains uncertainty columns, voxels.parquet (every mapped voxel: key, instance and its
evidence, occupancy, uncertainty), objects.ply (occupied instance voxels coloured by instance, replacing
the boxes), uncertainty.ply (every occupied voxel coloured by uncertainty) and reobserve.parquet.
Names and schemas: pipelines/io/tables/objects.py (docs/artifacts.md)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import open3d as o3d
import pyarrow as pa

from pipelines.core.voxel_hash import unpack, voxel_centres
from pipelines.io.tables.objects import (
    OBJECTS,
    PLY,
    REOBSERVE,
    UNCERTAINTY_PLY,
    VOXEL_OBJECT_COLUMNS,
    VOXEL_SIZE_KEY,
    VOXELS,
)
from pipelines.objects.model import entry_names
from pipelines.objects.voxels.grid import NONE
from pipelines.objects.voxels.mapper import VoxelMapper
from pipelines.objects.voxels.summary import InstanceRow

BACKGROUND_GREY = 0.6


def instance_colour(instance: np.ndarray) -> np.ndarray:
    """(N, 3) RGB in [0, 1], stable per instance id (golden-ratio hues), grey for NONE."""
    hue = (np.asarray(instance) * 0.618034) % 1.0
    hsv = np.stack([hue, np.full_like(hue, 0.75), np.full_like(hue, 0.95)], axis=1)
    rgb = matplotlib.colors.hsv_to_rgb(hsv)
    rgb[np.asarray(instance) == NONE] = BACKGROUND_GREY
    return rgb


def _cloud(path: Path, points: np.ndarray, colours: np.ndarray, **scalars: np.ndarray) -> None:
    pc = o3d.t.geometry.PointCloud(o3d.core.Tensor(points.astype(np.float32)))
    pc.point["colors"] = o3d.core.Tensor((255 * np.clip(colours, 0, 1)).astype(np.uint8))
    for name, values in scalars.items():
        pc.point[name] = o3d.core.Tensor(values.reshape(-1, 1))
    o3d.t.io.write_point_cloud(str(path), pc)


# InstanceRow attribute of each column the backend appends to objects.parquet (VOXEL_OBJECT_COLUMNS)
_ROW_ATTRIBUTE = {
    "semantic_uncertainty": "semantic",
    "semantic_vacuity": "vacuity",
    "expected_entropy": "expected_entropy",
    "geometric_uncertainty": "geometric",
    "instance_ambiguity": "ambiguity",
    "voxels": "voxels",
    "reobserve": "reobserve",
    "reclassify": "reclassify",
}


def uncertainty_columns(rows: list[InstanceRow], instances: list[int]) -> dict[str, pa.Array]:
    by_id = {r.id: r for r in rows}
    picked = [by_id[i] for i in instances]
    return {
        f.name: pa.array([getattr(r, _ROW_ATTRIBUTE[f.name]) for r in picked], f.type)
        for f in VOXEL_OBJECT_COLUMNS
    }


def write_voxel_artifacts(mapper: VoxelMapper, out: Path, labels: list[str]) -> None:
    """Add the backend's files to the stage folder `out` (after the shared ones were written)."""
    vm, grid = mapper.map, mapper.grid
    n = len(grid)
    keys = unpack(grid.index.codes[:n])
    ids, ev = grid.instance_evidence()
    inst = vm.voxel_instance
    col = np.where(inst[:, None] == ids, np.arange(ids.shape[1]), -1).max(axis=1)
    inst_ev = np.where(col >= 0, ev[np.arange(n), np.maximum(col, 0)], 0.0)
    table = pa.table({
        "key": pa.FixedSizeListArray.from_arrays(pa.array(keys.astype(np.int32).ravel()), 3),
        "instance": pa.array(inst.astype(np.int32)),
        "instance_evidence": pa.array(inst_ev.astype(np.float32)),
        "background_evidence": pa.array(ev[:, -2].astype(np.float32)),
        "total_evidence": pa.array(ev.sum(axis=1).astype(np.float32)),
        "occupancy": pa.array(vm.occupancy.astype(np.float32)),
        "hits": pa.array(grid.hits[:n].astype(np.int32)),
        "misses": pa.array(grid.misses[:n].astype(np.int32)),
        "vacuity": pa.array(vm.belief.vacuity.astype(np.float32)),
        "ambiguity": pa.array(vm.belief.ambiguity.astype(np.float32)),
    })  # fmt: skip
    VOXELS.write(table, out, metadata={VOXEL_SIZE_KEY: str(mapper.voxel).encode()})

    objects = OBJECTS.read(out)
    written = objects.column("instance").to_pylist()
    for name, values in uncertainty_columns(vm.rows, written).items():
        objects = objects.append_column(name, values)
    OBJECTS.write(objects, out)

    centres = voxel_centres(keys, mapper.voxel)
    mine = np.isin(inst, written)
    _cloud(PLY.path(out), centres[mine], instance_colour(inst[mine]), instance=inst[mine].astype(np.int32))
    semantic = {r.id: r.semantic for r in vm.rows}
    sem = np.array([semantic.get(int(i), 0.0) for i in inst])
    unc = np.where(mine, 1.0 - (1.0 - vm.belief.ambiguity) * (1.0 - sem), 0.0)
    occ = vm.occupied
    colours = matplotlib.colormaps["inferno"](0.15 + 0.85 * unc[occ])[:, :3]
    colours[~mine[occ]] = BACKGROUND_GREY
    _cloud(UNCERTAINTY_PLY.path(out), centres[occ], colours, uncertainty=unc[occ].astype(np.float32))

    names = entry_names(labels)
    flagged = [r for r in vm.rows if r.id in set(written) and (r.reobserve or r.reclassify)]
    views = {o.id: [int(mapper.scan.frame_ids[v.index]) for v in o.views] for o in mapper.instances}
    REOBSERVE.write(
        {
            "instance": [r.id for r in flagged],
            "label": [names[int(np.argmax(r.probs))] for r in flagged],
            "reobserve": [r.reobserve for r in flagged],
            "reclassify": [r.reclassify for r in flagged],
            "geometric_uncertainty": [r.geometric for r in flagged],
            "semantic_uncertainty": [r.semantic for r in flagged],
            "candidates": [[names[k] for k in np.argsort(-r.probs)[:3]] for r in flagged],
            "best_frames": [views[r.id] for r in flagged],
        },
        out,
    )
