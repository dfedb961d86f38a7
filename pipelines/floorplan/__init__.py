"""Sigma-FP floor plans: per-frame wall patches in the Plane Parameter Space, pose uncertainty
propagated into them, probabilistic fusion, thickness, doors and windows, rooms (docs/floorplan.md)."""

from pipelines.floorplan.floorplan_config import CONFIG, PRESETS
from pipelines.floorplan.floorplan_stage import Inputs, run

__all__ = ["CONFIG", "PRESETS", "Inputs", "run"]
