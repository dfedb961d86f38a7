"""The stages' configuration specs: every frame-reading stage has max_skipped_share, every default and
preset lies in its key's range, and every number key of a stage has a range (docs/configuration.md)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pytest

from pipelines.detections import detect_config, refine_detections_config
from pipelines.floorplan import floorplan_config
from pipelines.io.config import ConfigSpec, resolve_config
from pipelines.io.frame_config import READ_CONFIG
from pipelines.localize import localize_config
from pipelines.objects.boxes import boxes_config as objects_config
from pipelines.objects.voxels import voxels_config
from pipelines.places import places_config
from pipelines.poses import refine_poses_config

# every stage that reads a scan's frames (Scan.iter_frames), with its presets
FRAME_STAGES: dict[str, tuple[ConfigSpec, Mapping[str, Mapping[str, Any]]]] = {
    "floorplan": (floorplan_config.CONFIG, floorplan_config.PRESETS),
    "detect": (detect_config.CONFIG, detect_config.PRESETS),
    "refine-detections": (refine_detections_config.CONFIG, refine_detections_config.PRESETS),
    "objects boxes": (objects_config.CONFIG, objects_config.PRESETS),
    "objects voxels": (voxels_config.CONFIG, voxels_config.PRESETS),
    "refine-poses": (refine_poses_config.CONFIG, refine_poses_config.PRESETS),
    "localize build-map": (localize_config.BUILD_CONFIG, localize_config.BUILD_PRESETS),
    "localize query": (localize_config.QUERY_CONFIG, localize_config.QUERY_PRESETS),
}
STAGES = {**FRAME_STAGES, "places": (places_config.SIM_CONFIG, places_config.PRESETS)}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@pytest.mark.parametrize("stage", FRAME_STAGES)
def test_frame_reading_stages_share_the_read_keys(stage: str) -> None:
    spec, _ = FRAME_STAGES[stage]
    assert {k: spec[k] for k in READ_CONFIG} == READ_CONFIG


@pytest.mark.parametrize("stage", STAGES)
def test_defaults_and_presets_lie_in_the_ranges(stage: str) -> None:
    spec, presets = STAGES[stage]
    for key, param in spec.items():
        if param.bounds is not None:
            values = param.default if isinstance(param.default, list) else [param.default]
            assert all(v in param.bounds for v in values), (key, param.default, param.bounds)
    for name in presets:
        resolve_config(spec, presets, name)  # raises when a preset leaves a range


@pytest.mark.parametrize("stage", STAGES)
def test_every_number_key_has_a_range(stage: str) -> None:
    """A new numeric key states what makes sense for it; the reviewer sees it in the spec."""
    spec, _ = STAGES[stage]
    unbounded = [
        k
        for k, p in spec.items()
        if p.bounds is None
        and p.choices is None
        and (_is_number(p.default) or (isinstance(p.default, list) and all(map(_is_number, p.default))))
    ]
    assert unbounded == []
