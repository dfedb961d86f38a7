"""Place categorization from mapped objects with object–place knowledge bases, and active line-of-sight
selection for a pan camera (MDP next best view over the planned path); docs/places.md."""

from pipelines.places.places_config import CONFIG, PRESETS, SIM_CONFIG
from pipelines.places.places_stage import Inputs, run

__all__ = ["CONFIG", "PRESETS", "SIM_CONFIG", "Inputs", "run"]
