"""`semmap batch BATCH.toml`: a rich live table per scan while it runs, a summary and the exit code."""

from __future__ import annotations

import logging
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import click
from rich.live import Live
from rich.table import Table

from semmap_cli.options import LazyChoice, force_option, strict_option
from semmap_cli.ui import Ui, command

if TYPE_CHECKING:
    from pipelines.runner.batch_file import Batch
    from pipelines.runner.run import ScanRun

PARTIAL_FAILURE_EXIT = 3  # some scans failed; the others finished and are in the history


def _executors() -> tuple[str, ...]:
    from pipelines.runner.executors import EXECUTORS  # the runner imports every stage

    return EXECUTORS


class ScanBoard:
    """Per scan: its state, current stage, stages done and time; fed from dask worker events (another
    thread) and drawn by rich Live."""

    def __init__(self, batch: Batch):
        self.n_stages = len(batch.pipeline.stages)
        self.rows = {
            name: {
                "state": "queued",
                "stage": "",
                "done": 0,
                "skipped": 0,
                "t0": None,
                "time": None,
                "error": "",
            }
            for name in batch.scans
        }
        self.lock = threading.Lock()

    def event(self, scan: str, stage: str, state: str) -> None:
        with self.lock:
            row = self.rows[scan]
            if row["t0"] is None:
                row["t0"] = time.monotonic()
            if state == "running":
                row.update(state="running", stage=stage)
            else:
                row["done"] += 1
                row["skipped"] += state == "skipped"

    def finished(self, result: ScanRun) -> None:
        with self.lock:
            row = self.rows[result.scan]
            row.update(
                state="done" if result.ok else "FAILED",
                stage="",
                time=result.time_s,
                error=result.error or "",
            )
            row["done"] = len(result.stages)
            row["skipped"] = sum(s.skipped for s in result.stages)

    def render(self) -> Table:
        table = Table(title="semmap batch", title_justify="left")
        for col in ("scan", "state", "stage", "stages", "up to date", "time (s)", "error"):
            table.add_column(col)
        with self.lock:
            for name, r in self.rows.items():
                took = (
                    r["time"]
                    if r["time"] is not None
                    else (None if r["t0"] is None else round(time.monotonic() - r["t0"], 1))
                )
                style = {"FAILED": "red", "done": "green", "running": "yellow"}.get(r["state"], "")
                table.add_row(
                    name,
                    f"[{style}]{r['state']}[/]" if style else r["state"],
                    r["stage"],
                    f"{r['done']}/{self.n_stages}",
                    str(r["skipped"]),
                    "" if took is None else str(took),
                    r["error"],
                )
        return table


@click.command(
    "batch",
    help=f"""Run a pipeline over many scans: BATCH.toml names `pipeline` (a pipeline file), `scans`
(folders or globs), `output` (OUTPUT/<scan>/ per scan) and `history` (a Parquet file every batch
appends its metrics to). One task per scan on dask.distributed: a LocalCluster of --workers processes
by default, or the scheduler at --scheduler (your cluster, Kubernetes or job queue runs it unchanged;
its workers need semmap installed and the paths visible); --executor local runs the scans one after
another in this process. A live table shows each scan's progress on a terminal.

A failing scan is reported with its one-line error and the others finish; the exit code is then
{PARTIAL_FAILURE_EXIT} (0: all succeeded; 2: the batch or pipeline file is wrong and nothing ran). A rerun
resumes: stages that are up to date are skipped, so only the scans that failed or did not finish do work.
Docs: docs/batch.md (formats, history schema, a crontab line).

\b
Example:
  semmap batch example_data/batch_home.toml --workers 2
  semmap batch example_data/batch_home.toml --executor local --json
  semmap report out/batch-home/history.parquet out/batch-home/report --fail-on-regression 0.02
""",
)
@click.argument("batch_file", metavar="BATCH.toml", type=click.Path(path_type=Path))
@click.option(
    "--executor", type=LazyChoice(_executors), default="dask", show_default=True, help="Where scans run."
)
@click.option(
    "--scheduler",
    metavar="tcp://HOST:8786",
    default=None,
    help="An existing dask scheduler (default: a LocalCluster).",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="LocalCluster worker processes (default: one per core).",
)
@force_option("every stage's output of every scan")
@strict_option
@command
def batch(
    batch_file: Path,
    executor: str,
    scheduler: str | None,
    workers: int | None,
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.runner.batch import run_batch
    from pipelines.runner.batch_file import load_batch

    plan = load_batch(batch_file)
    if not ui.verbose:  # importing distributed sets its loggers to INFO (its cluster's life); -v keeps them
        import distributed  # noqa: F401

        logging.getLogger("distributed").setLevel(logging.ERROR)
    board = ScanBoard(plan)
    live = Live(get_renderable=board.render, console=ui.err, refresh_per_second=4, transient=True)
    show = ui.err.is_terminal and not (ui.quiet or ui.as_json)
    if show:
        live.start()
    try:
        run = run_batch(
            plan,
            executor,
            scheduler=scheduler,
            workers=workers,
            force=force,
            strict=strict,
            notify=board.event,
            on_done=board.finished,
        )
    finally:
        if show:
            live.stop()
    if not (ui.quiet or ui.as_json):
        ui.out.print(board.render())
        done = len(run.results) - len(run.failed)
        ui.out.print(
            f"run {run.run_id} (semmap {run.git_revision}): {done} of {len(run.results)} scans done;"
            f" history → {plan.history}"
        )
    ui.print_json(
        {
            "run_id": run.run_id,
            "git_revision": run.git_revision,
            "history": str(plan.history),
            "scans": [r.to_json() for r in run.results],
        }
    )
    for r in run.failed:
        if ui.verbose and r.traceback:
            ui.err.print(r.traceback, markup=False, highlight=False)
        ui.error(f"scan {r.scan}: {r.error}")
    if run.failed:
        sys.exit(PARTIAL_FAILURE_EXIT)
