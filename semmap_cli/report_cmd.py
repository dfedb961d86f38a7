"""`semmap report HISTORY OUT`."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from pipelines.errors import BadInputError
from semmap_cli.ui import Ui, command

REGRESSION_EXIT = 3


@click.command(
    "report",
    help=f"""Write a Markdown and a static HTML report of a `semmap batch` history into OUT/
(report.md, report.html with its charts inlined, and the charts as PNG): the latest run and its
failures, its changes against the previous run, the latest values per scan, each scan's pictures
(floor plan, objects; linked from the scan's output folder, so keep the report beside the batch
output), and from the second run on each headline metric over runs and per scan.

With --fail-on-regression TOL the exit code is {REGRESSION_EXIT} when a metric of a scan fell by more than
TOL (absolute, in the metric's units) against the previous run, or a scan that ran before now fails
(for cron alerting; which metrics count and which way: docs/batch.md). The report is written either way.

\b
Example:
  semmap batch example_data/batch_home.toml --executor local
  semmap report out/batch-home/history.parquet out/batch-home/report
  semmap report out/batch-home/history.parquet out/batch-home/report --fail-on-regression 0.02
""",
)
@click.argument("history", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--fail-on-regression",
    "tolerance",
    type=click.FloatRange(min=0),
    default=None,
    metavar="TOL",
    help=f"Exit {REGRESSION_EXIT} when a metric fell by more than TOL against the previous run.",
)
@command
def report(history: Path, out: Path, tolerance: float | None, ui: Ui) -> None:
    from pipelines.runner.history import read_history
    from pipelines.runner.report import REPORT_HTML, write_history_report  # pandas, matplotlib

    frame = read_history(history).to_pandas()
    if frame.empty:
        raise BadInputError(history, "holds no run")
    comparison = write_history_report(frame, out, tolerance, str(history))
    reg = comparison.regressions
    ui.table(
        f"history report → {out / REPORT_HTML}",
        [
            ("runs", frame["run_id"].nunique()),
            ("latest run", comparison.latest),
            ("compared with", comparison.previous),
            ("metrics compared", len(comparison.changes)),
            ("regressions", len(reg) if tolerance is not None else "not checked (no --fail-on-regression)"),
        ]
        + [
            (f"{r.scan} {r.stage} {r.metric}", f"{r.previous:.4g} → {r.latest:.4g}") for r in reg.itertuples()
        ],
    )
    ui.print_json(
        {
            "out": str(out),
            "latest": comparison.latest,
            "previous": comparison.previous,
            "regressions": reg.to_dict(orient="records"),
        }
    )
    if len(reg):
        sys.exit(REGRESSION_EXIT)
