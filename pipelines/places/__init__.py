"""Place categorization from mapped objects with object–place knowledge bases, and active line-of-sight
selection for a pan camera (MDP next best view over the planned path); docs/places.md."""

from pipelines.places.places_config import CONFIG, PRESETS, SIM_CONFIG
from pipelines.places.places_stage import run
from pipelines.places.plan_views_stage import plan_views

__all__ = ["CONFIG", "PRESETS", "SIM_CONFIG", "plan_views", "run"]
