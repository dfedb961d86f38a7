"""`semmap places simulate SCAN OUT`: each pan policy simulated through a synthetic scan → OUT/places_sim/."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import resolve_config
from semmap_cli.options import (
    ReferenceCommand,
    config_options,
    force_option,
    preset_option,
    presets_and_keys,
)
from semmap_cli.ui import Ui, command


def _presets() -> list[str]:
    from pipelines.places import PRESETS  # the knowledge bases and the planner (numpy, scipy)

    return list(PRESETS)


def _reference() -> str:
    from pipelines.places import PRESETS, SIM_CONFIG

    return presets_and_keys(PRESETS, SIM_CONFIG, "docs/places.md")


@click.command(
    "simulate",
    cls=ReferenceCommand,
    reference=_reference,
    help="""Simulate place categorization along a synthetic SCAN's trajectory with each pan policy.

Pan cameras driven through SCAN's ground-truth layout (gt/layout.json, gt/trajectory.parquet), a
simulated detector, online categorization, for each of `policies` (mdp, fixed, rotating, explore).
Writes OUT/places_sim/traces.parquet (per policy and path step: the room the robot is in, the predicted
category of every room, the pan), which `semmap eval places OUT SCAN` scores.

\b
Example:
  semmap places simulate example_data/home3 out/home3
  semmap eval places out/home3 example_data/home3 --json
  semmap places simulate example_data/home3 out/home3-open --preset open-vocabulary --set seed=2
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@preset_option(_presets)
@config_options
@force_option("OUT/places_sim")
@command
def simulate(
    scan: Path,
    out: Path,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    ui: Ui,
) -> None:
    from pipelines.io.scan_reader import Scan
    from pipelines.places import PRESETS, SIM_CONFIG
    from pipelines.places.simulate_stage import Inputs, run

    config = resolve_config(SIM_CONFIG, PRESETS, preset, config_file, overrides)
    result = run(Inputs(Scan.open(scan)), out, config, ui.progress(), force=force)
    c = result.counts
    rows = [(k, c.get(k)) for k in ("policies", "steps", "places")]
    rows.append(("time (s)", result.timings_s.get("total")))
    ui.stage_summary(f"places simulation of {scan}", result, rows)
