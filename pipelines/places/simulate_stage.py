"""The `places_sim` stage of `semmap places simulate`: every pan policy of the configuration simulated
along a synthetic scan's trajectory through its ground-truth layout (simulate.py), one trace per policy
into OUT/places_sim/traces.parquet (pipelines/io/tables/places.py: TRACES), which `semmap eval places`
judges against the scan's rooms.

The simulation is the method under test (cameras, a simulated detector, online categorization); eval/
reads only its traces. `strict` is accepted like every stage's, but there is nothing to skip: a broken
layout or trajectory fails the run with BadInputError. The progress ticks once per policy simulated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipelines.io.artifacts import StageOutput
from pipelines.io.inputs import SCAN, Input
from pipelines.io.scan_reader import Scan
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables.places import SIM_STAGE_DIR, write_traces
from pipelines.places.simulate import load_world, simulate

STAGE = SIM_STAGE_DIR
INPUTS = (Input(SCAN),)  # a synthetic scan: gt/layout.json, gt/trajectory.parquet and its label set
OUTPUTS = (STAGE,)


@dataclass(frozen=True)
class Inputs:
    """What the simulation reads: the synthetic scan whose ground truth it drives through."""

    scan: Scan


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Simulate each policy of config["policies"] (keys: SIM_CONFIG) into OUT/places_sim/ (skipped when
    up to date unless `force`)."""
    progress = progress or SilentProgress()
    world = load_world(inputs.scan.root, config["step_s"], config["stops"])
    policies = list(config["policies"])
    with StageOutput(out_dir, STAGE, config, inputs=[inputs.scan.root], force=force) as st:
        if st.up_to_date:
            return st.result
        progress.start(len(policies), "simulating pan policies")
        traces = {}
        for name in policies:
            traces[name] = simulate(world, config, name)
            progress.advance()
        progress.finish()
        write_traces(traces, config["categories"], st.dir)
        st.counts.update(policies=len(policies), steps=len(world.path), places=len(world.places))
    return st.result
