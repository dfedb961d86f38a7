"""Terminal output shared by every command: errors, warnings, progress bars, summary tables, --json."""

from __future__ import annotations

import functools
import json
import logging
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from pipelines.errors import SemmapError
from pipelines.io.stage import SHOWN_WARNINGS, StageResult

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM, what a shell reports for a process SIGTERM ended


class Terminated(BaseException):
    """SIGTERM (cron, `timeout`, a job queue stopping the job) as an exception, so it unwinds through
    the same cleanup as Ctrl-C: not an Exception, so no `except Exception` of a stage swallows it."""


class Ui:
    """What a command needs to talk to the user, honouring -v, --quiet and --json."""

    def __init__(self, verbose: bool = False, quiet: bool = False, as_json: bool = False):
        self.verbose = verbose
        self.quiet = quiet
        self.as_json = as_json
        self.out = Console(highlight=False, soft_wrap=True)
        self.err = Console(stderr=True, highlight=False, soft_wrap=True)
        self._bars: list[RichProgress] = []
        self._warnings = 0  # warnings reported by this command
        self._unshown = 0  # of those, the ones past SHOWN_WARNINGS not yet summarized
        logging.basicConfig(
            level=logging.DEBUG if verbose else logging.ERROR, format="%(levelname)s %(name)s: %(message)s"
        )

    def progress(self) -> RichProgress:
        """A progress bar on stderr; drawn only on a terminal (cron logs get no bar residue)."""
        bar = RichProgress(self, enabled=self.err.is_terminal and not (self.quiet or self.as_json))
        self._bars.append(bar)
        return bar

    def close(self) -> None:
        """Stop any progress bar a failing command left running, so its error line stands alone, and
        count the warnings that no stage summary has accounted for."""
        for bar in self._bars:
            bar.finish()
        self._summarize_warnings()

    def warn(self, message: str, console: Console | None = None) -> None:
        """`warning: MESSAGE` on stderr (on `console`, a progress bar's, while one is drawn). Past the
        first SHOWN_WARNINGS of a command, warnings are only counted, for one summary line."""
        self._warnings += 1
        if self._warnings > SHOWN_WARNINGS:
            self._unshown += 1
        elif not self.quiet:
            (console or self.err).print(f"[yellow]warning:[/] {escape(message)}", markup=True)

    def _summarize_warnings(self, result: StageResult | None = None) -> None:
        """One line for the warnings not shown, pointing at the stage's file that holds them all."""
        if self._unshown and not self.quiet:
            if result is not None and result.warnings_file is not None:
                where = f"all {result.total_warnings} in {result.warnings_file}"
            else:  # not a stage's (an import's), or several stages' (`semmap run`): each has its own file
                where = f"{self._warnings} in all"
            self.err.print(f"[yellow]warning:[/] ... and {self._unshown} more ({escape(where)})", markup=True)
        self._unshown = 0

    def error(self, message: str) -> None:
        self.err.print(f"error: {message}", markup=False)

    def table(self, title: str, rows: list[tuple[str, Any]]) -> None:
        """A two-column summary table on stdout (not with --json, which prints data instead)."""
        if self.as_json or self.quiet:
            return
        t = Table(title=title, show_header=False, title_justify="left")
        t.add_column(style="bold")
        t.add_column()
        for k, v in rows:
            t.add_row(k, _fmt(v))
        self.out.print(t)

    def stage_summary(
        self, title: str, result: StageResult, rows: list[tuple[str, Any]], data: dict[str, Any] | None = None
    ) -> None:
        """A stage's summary table titled "TITLE → its output folder" (saying when it was up to date and
        skipped), then with --json `data` (default: the stage's result)."""
        self._summarize_warnings(result)
        skipped = " (up to date, skipped)" if result.skipped else ""
        self.table(f"{title} → {result.out_dir}{skipped}", rows)
        self.print_json(result.to_json() if data is None else data)

    def print_json(self, data: Any) -> None:
        if self.as_json:
            click.echo(json.dumps(data, indent=2, default=str))


class RichProgress:
    """The Progress protocol of pipelines.io.stage, drawn as a rich progress bar on stderr."""

    def __init__(self, ui: Ui, enabled: bool):
        self.ui = ui
        self.enabled = enabled
        self._bar: Progress | None = None
        self._task = None

    def start(self, total: int | None, description: str) -> None:
        if not self.enabled:
            return
        self.finish()
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeRemainingColumn(),
            console=self.ui.err,
            transient=True,
        )
        self._bar.start()
        self._task = self._bar.add_task(description, total=total, rate="")

    def advance(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.advance(self._task, n)
            task = self._bar.tasks[0]
            if task.speed:
                self._bar.update(self._task, rate=f"{task.speed:5.1f} frames/s")

    def warn(self, message: str) -> None:
        self.ui.warn(message, None if self._bar is None else self._bar.console)

    def finish(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return ", ".join(map(str, v)) or "—"
    if v is None:
        return "—"
    return str(v)


def command(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add -v/--quiet/--json to a click command and map semmap errors, Ctrl-C and SIGTERM to one line
    and an exit code."""

    @click.option("-v", "--verbose", is_flag=True, help="Debug logging and tracebacks.")
    @click.option("-q", "--quiet", is_flag=True, help="No progress bars or tables.")
    @click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
    @functools.wraps(fn)
    def wrapper(*args: Any, verbose: bool, quiet: bool, as_json: bool, **kwargs: Any) -> Any:
        ui = Ui(verbose, quiet, as_json)
        try:
            with _sigterm_raises():
                try:
                    return fn(*args, ui=ui, **kwargs)
                finally:
                    ui.close()
        except SemmapError as exc:
            if verbose:
                traceback.print_exc()
            ui.error(str(exc))
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            ui.error("interrupted; nothing was written")
            sys.exit(EXIT_INTERRUPTED)
        except Terminated:
            ui.error("terminated; nothing was written")
            sys.exit(EXIT_TERMINATED)
        except click.exceptions.Exit:
            raise
        except Exception as exc:  # internal errors: exit 1, traceback with -v
            if verbose:
                traceback.print_exc()
            ui.error(f"internal error: {type(exc).__name__}: {exc} (run with -v for the traceback)")
            sys.exit(1)

    return wrapper


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises Terminated in the main thread (the only one Python delivers
    signals to; elsewhere, e.g. a command called from a worker thread, the handler stays as it was).
    A second SIGTERM while the first unwinds is ignored, so the cleanup is not cut short; the
    previous handler is restored after the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: FrameType | None) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
