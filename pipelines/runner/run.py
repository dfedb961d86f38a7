"""One scan through a pipeline: its stages in order (each skipped when up to date), stopping at the first
failure, which is recorded instead of raised, so a batch goes on with its other scans."""

from __future__ import annotations

import re
import shutil
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pipelines.errors import SemmapError
from pipelines.io.stage import Progress, SilentProgress
from pipelines.io.tables.reports import EVAL_DIR
from pipelines.runner.context import RunContext
from pipelines.runner.metrics import read_report_metrics
from pipelines.runner.pipeline_file import Pipeline

# Hidden work folders of atomic writes (pipelines/io/atomic.py, the detect stage's staging and swap).
_STALE = re.compile(r"^\..+\.(tmp|old)-(\d+-)?[0-9a-f]{8}$")
RUN_STAGE = "run"  # the history's stage name for what concerns the whole scan (failed, time_s)

Notify = Callable[[str, str, str], None]  # (scan, stage, state: running | done | skipped)


@dataclass
class StageRun:
    """One entry's run: `stage` is the entry's name, `definition` the registry stage it runs."""

    stage: str
    definition: str
    skipped: bool
    time_s: float | None
    out_dir: str
    counts: dict[str, Any] = field(default_factory=dict)


@dataclass
class ScanRun:
    """What one scan's run did: its stages, its metrics (stage, metric, value, config fingerprint) and,
    when it failed, the one-line error, the stage, the exit code and (for -v) the traceback."""

    scan: str
    source: str
    out: str
    stages: list[StageRun] = field(default_factory=list)
    metrics: list[tuple[str, str, float, str]] = field(default_factory=list)
    error: str | None = None
    failed_stage: str | None = None
    exit_code: int = 0
    traceback: str | None = None
    time_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def ran(self) -> list[str]:
        """The stages that did work (were not up to date)."""
        return [s.stage for s in self.stages if not s.skipped]

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("traceback")
        return out


def remove_stale(contexts: list[RunContext]) -> list[Path]:
    """Remove the hidden work folders a killed run left in OUT, OUT/eval, the entries' own roots and the
    working scans a stage writes into; a run owns its OUT, so any there now are leftovers."""
    roots = {c.out for c in contexts} | {c.out / EVAL_DIR for c in contexts} | {c.root for c in contexts}
    roots |= {c.scan_root for c in contexts if c.folder is None}
    removed = []
    for root in sorted(roots):
        if root.is_dir():
            for p in root.iterdir():
                if _STALE.match(p.name) and p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p, ignore_errors=True)
                    removed.append(p)
    return removed


def run_scan(
    pipeline: Pipeline,
    scan: str,
    source: str | Path,
    out: str | Path,
    *,
    force: bool = False,
    strict: bool = False,
    progress: Progress | None = None,
    notify: Notify | None = None,
) -> ScanRun:
    """Run the pipeline's stages on SOURCE into OUT; `scan` names it in the result and the history."""
    t0 = time.perf_counter()
    progress = progress or SilentProgress()
    contexts = [
        pipeline.context(s, Path(source), Path(out), progress, force, strict) for s in pipeline.stages
    ]
    result = ScanRun(scan, str(source), str(out))
    notify = notify or (lambda *_: None)
    remove_stale(contexts)
    for stage, ctx in zip(pipeline.stages, contexts, strict=True):
        notify(scan, stage.name, "running")
        try:
            res = stage.definition.run(ctx, stage.options, stage.config)
            metrics = read_report_metrics(res.out_dir) if stage.definition.report else {}
        except SemmapError as exc:
            _fail(result, stage.name, str(exc), exc.exit_code)
            break
        except Exception as exc:  # an internal error of one scan must not stop a batch
            _fail(result, stage.name, f"internal error: {type(exc).__name__}: {exc}", 1)
            break
        took = res.timings_s.get("total")
        result.stages.append(
            StageRun(stage.name, stage.definition.name, res.skipped, took, str(res.out_dir), dict(res.counts))
        )
        result.metrics += [(stage.name, k, v, stage.fingerprint) for k, v in metrics.items()]
        if took is not None:
            result.metrics.append((stage.name, "time_s", float(took), stage.fingerprint))
        notify(scan, stage.name, "skipped" if res.skipped else "done")
    result.time_s = round(time.perf_counter() - t0, 3)
    return result


def _fail(result: ScanRun, stage: str, message: str, code: int) -> None:
    result.error = f"{stage}: {message}"
    result.failed_stage = stage
    result.exit_code = code
    result.traceback = traceback.format_exc()
