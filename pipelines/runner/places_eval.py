"""`semmap eval places`: the simulation it needs, run outside eval/ (which imports no method package).

The pan policies are judged on the traces of the place-categorization simulator (pipelines.places);
this thin layer runs it and hands the traces to eval.places.evaluate, so the CLI only parses, calls and
renders, and the import rule of eval/ holds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from eval import places as places_eval
from eval.report import Report
from pipelines.io.config import ConfigSpec, resolve_config
from pipelines.io.inputs import SCAN, Input
from pipelines.places import SIM_CONFIG
from pipelines.places.simulate import simulate_policies

CONFIG: ConfigSpec = SIM_CONFIG
INPUTS = (Input(SCAN),)  # a synthetic scan: its gt/layout.json and gt/trajectory.parquet


def evaluate_places(scan: Path, config: dict[str, Any] | None = None) -> Report:
    """Simulate every pan policy of `config` along synthetic SCAN's trajectory and evaluate the traces;
    `config` sets keys of SIM_CONFIG (the others keep their defaults)."""
    cfg = resolve_config(CONFIG, values=config)
    return places_eval.evaluate(simulate_policies(Path(scan), cfg), Path(scan), cfg)
