"""The object-map backends `semmap objects --backend NAME` offers: one entry per primitive.

A backend is its configuration (keys and presets, resolved by the CLI or the caller) and a mapper
factory; the stage (stage.py) streams the frames into the mapper and writes what it returns with the
shared artifacts (artifacts.py), then the backend's own files (`write_extra`, when it has any). A
backend that needs the scan itself (the voxels backend shows a vision-language model the RGB frames)
gets it as the factory's `scan` argument (`needs_scan`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from pipelines.errors import ConfigError
from pipelines.io.config import Param
from pipelines.objects.boxes import boxes_config
from pipelines.objects.boxes.mapper import BoxMapper
from pipelines.objects.inputs import FrameDetections, FrameView
from pipelines.objects.model import MapObject
from pipelines.objects.voxels import voxels_config
from pipelines.objects.voxels.artifacts import write_voxel_artifacts
from pipelines.objects.voxels.mapper import VoxelMapper


class Mapper(Protocol):
    """What the stage needs of a backend's map state."""

    counts: dict[str, int]
    timings: dict[str, float]

    def step(self, frame: int, view: FrameView, dets: FrameDetections) -> None: ...
    def finish(self) -> list[MapObject]: ...
    def resolved_links(self, written: set[int]) -> list[tuple[int, int, int]]: ...


@dataclass(frozen=True)
class Backend:
    name: str
    description: str
    config: dict[str, Param]
    presets: dict[str, dict]
    default_preset: str
    make_mapper: Callable[..., Mapper]  # (config, session, previous objects[, scan=])
    needs_scan: bool = False
    write_extra: Callable[[Mapper, Path, list[str]], None] | None = None  # (mapper, stage dir, labels)


BACKENDS: dict[str, Backend] = {
    boxes_config.BACKEND_BOXES: Backend(
        name=boxes_config.BACKEND_BOXES,
        description="LTC-Mapping: 3D boxes with corner visibility flags, duplicate merging, non-detections",
        config=boxes_config.CONFIG,
        presets=boxes_config.PRESETS,
        default_preset=boxes_config.DEFAULT_PRESET,
        make_mapper=BoxMapper,
    ),
    boxes_config.BACKEND_VOXELS: Backend(
        name=boxes_config.BACKEND_VOXELS,
        description="Voxeland: sparse voxels, Dirichlet evidence for instances and categories, uncertainty",
        config=voxels_config.CONFIG,
        presets=voxels_config.PRESETS,
        default_preset=voxels_config.DEFAULT_PRESET,
        make_mapper=VoxelMapper,
        needs_scan=True,
        write_extra=write_voxel_artifacts,
    ),
}


def get_backend(name: str) -> Backend:
    """The backend called `name`; ConfigError lists the valid ones otherwise."""
    if name not in BACKENDS:
        raise ConfigError("--backend", f"unknown backend {name!r} (valid backends: {', '.join(BACKENDS)})")
    return BACKENDS[name]
