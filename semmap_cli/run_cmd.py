"""`semmap run PIPELINE.toml SCAN OUT`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from semmap_cli.options import ReferenceCommand, force_option, strict_option
from semmap_cli.ui import Ui, command

if TYPE_CHECKING:
    from pipelines.runner.run import ScanRun


def stage_lines() -> list[str]:
    """One line per stage a pipeline file can name: NAME: INPUTS → OUTPUTS, then its summary (`?`: an
    optional input, `else`: what it reads when no entry writes the kind); from the declarations."""
    from pipelines.runner.registry import catalogue  # imports every stage and evaluation

    lines = []
    for s in catalogue():
        reads = ", ".join(i["text"] for i in s["inputs"]) or "SOURCE"
        writes = ", ".join(s["outputs"]) or "report"
        lines += [f"  {s['stage']}: {reads} → {writes}", f"      {s['summary']}"]
    return lines


def _stage_list() -> str:
    """The Stages section of the help."""
    return "\b\nStages (inputs → outputs; ?: optional):\n" + "\n".join(stage_lines())


@click.command(
    "run",
    cls=ReferenceCommand,
    reference=_stage_list,
    help="""Run the stages PIPELINE.toml names on SCAN into OUT, in dependency order; stages whose
artifacts are up to date are skipped. One summary at the end: each stage (ran or up to date, time,
where it wrote) and the headline metrics of the evaluations. With an `import` stage SCAN is the
dataset folder and the other stages read OUT/scan/. Pipeline format: docs/batch.md; the stages
are listed below (`semmap run --list`, with --json machine readable).

\b
Example:
  semmap run example_data/pipeline_home.toml example_data/home3 out/home3
  semmap run example_data/pipeline_home.toml example_data/home3 out/home3 --json | jq .metrics
  semmap run --list
""",
)
@click.argument("pipeline", type=click.Path(path_type=Path), required=False)
@click.argument("scan", type=click.Path(path_type=Path), required=False)
@click.argument("out", type=click.Path(path_type=Path), required=False)
@click.option("--list", "list_stages", is_flag=True, help="List the stages a pipeline can name, and exit.")
@force_option("every stage's output")
@strict_option
@command
def run(
    pipeline: Path | None, scan: Path | None, out: Path | None, list_stages: bool, force: bool, strict: bool,
    ui: Ui,
) -> None:  # fmt: skip
    from pipelines.runner.pipeline_file import load_pipeline
    from pipelines.runner.registry import catalogue
    from pipelines.runner.run import run_scan

    if list_stages:
        if ui.as_json:
            ui.print_json(catalogue())
        else:
            click.echo("\n".join(stage_lines()))
        return
    if pipeline is None or scan is None or out is None:
        ui.error("PIPELINE, SCAN and OUT are required (or --list)")
        sys.exit(2)

    plan = load_pipeline(pipeline)
    result = run_scan(plan, scan.name, scan, out, force=force, strict=strict, progress=ui.progress())
    show_scan(ui, result, f"pipeline {plan.name} on {scan} → {out}")
    ui.print_json(result.to_json())
    if not result.ok:
        if ui.verbose and result.traceback:
            ui.err.print(result.traceback, markup=False, highlight=False)
        ui.error(result.error)
        sys.exit(result.exit_code)


def show_scan(ui: Ui, result: ScanRun, title: str) -> None:
    """The stages table, then one table of headline metrics per evaluation stage."""
    from pipelines.runner.registry import STAGES

    ui.table(
        title,
        [
            (s.stage, f"{'up to date' if s.skipped else 'ran'}, {s.time_s} s → {s.out_dir}")
            for s in result.stages
        ]
        + ([(result.failed_stage, "failed")] if result.failed_stage else []),
    )
    values = {(stage, metric): v for stage, metric, v, _ in result.metrics}
    for s in result.stages:
        keys = [k for k in STAGES[s.definition].headline if (s.stage, k) in values]
        if keys:
            ui.table(f"{s.stage} → {s.out_dir}/report.md", [(k, values[s.stage, k]) for k in keys])
