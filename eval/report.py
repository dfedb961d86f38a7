"""One evaluation shape: every `semmap eval` task's `evaluate(pred, gt, config)` returns a Report, and
`write(report, out)` puts report.json, report.md, the per-item matches (matches.parquet) and the pictures
into PRED/eval/TASK/ all or nothing.

report.json is `Report.to_json()`: the metrics (nested, stable keys read by cron jobs and dashboards)
with NaN and infinities as null; a metric with nothing to measure is None (eval/metrics.py), shown as
"—" in report.md and the CLI's table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
from matplotlib.figure import Figure

from pipelines.draw import save
from pipelines.io.atomic import atomic_directory
from pipelines.io.tables import reports


@dataclass
class Report:
    """What one evaluation found: written by `write`, shown by the CLI and the runner.

    `metrics` is the whole report.json body in its order; `tables` names its top-level keys that map row
    names to rows of columns (a per-class table: report.md draws them apart); `headline` the dotted keys a
    summary table shows; `match_table` the per-item matches (one row per prediction↔truth pair and per
    unmatched item, `reports.MATCHES`), written as matches.parquet; `matches` further per-item outcomes
    for pictures and the Python API (not written); `figures` the pictures, drawn only by `write` (name →
    a function making the figure); `read` the files and folders it read; `out` where the report goes by
    default (PRED/eval/TASK, `default_out`).
    """

    task: str
    metrics: dict[str, Any]
    headline: tuple[str, ...]
    out: Path
    tables: tuple[str, ...] = ()
    match_table: pa.Table | None = None
    matches: Mapping[str, Any] = field(default_factory=dict)
    figures: Mapping[str, Callable[[], Figure]] = field(default_factory=dict)
    notes: str = ""
    read: tuple[Path, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The report.json content: the metrics with non-finite numbers as None."""
        return _clean(dict(self.metrics))

    def flat(self) -> dict[str, Any]:
        """Every metric under its dotted key ("walls.f1_50"), as in report.json."""
        return dict(flatten(self.to_json()))


def default_out(root: Path, task: str) -> Path:
    """ROOT/eval/TASK, the one place rule: ROOT is the output folder holding the evaluated stage folder
    (OUT for OUT/floorplan), or the scan for what a scan holds itself (its detections, a simulation)."""
    return Path(root) / reports.EVAL_DIR / task


def flatten(report: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested report keys as dotted (key, value) rows, e.g. ("walls.f1_50", 0.93)."""
    rows: list[tuple[str, Any]] = []
    for k, v in report.items():
        if isinstance(v, Mapping):
            rows += flatten(v, f"{prefix}{k}.")
        else:
            rows.append((f"{prefix}{k}", v))
    return rows


def _clean(value: Any) -> Any:
    """NaN and infinities become null (JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "—" if v is None else str(v)


def _table(name: str, rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Markdown lines of a table whose rows are named (e.g. one per class) and hold the same columns."""
    cols = list(dict.fromkeys(c for row in rows.values() for c in row))
    lines = ["", f"## {name}", "", f"| {name} | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    return lines + [
        f"| {r} | " + " | ".join(_fmt(row.get(c)) for c in cols) + " |" for r, row in rows.items()
    ]


def write(report: Report, out: Path | None = None) -> dict[str, Any]:
    """Write report.json, report.md (a key/value table, then each of `report.tables`), matches.parquet
    (when the report has a `match_table`) and one PNG per figure into `out` (default `report.out`), all
    or nothing; returns the report as written."""
    clean = report.to_json()
    lines = [f"# {report.task} evaluation", ""]
    if report.notes:
        lines += [report.notes, ""]
    lines += ["| metric | value |", "|---|---|"]
    body = {k: v for k, v in clean.items() if k not in report.tables}
    lines += [f"| `{k}` | {_fmt(v)} |" for k, v in flatten(body)]
    for name in report.tables:
        lines += _table(name, clean.get(name) or {})
    if report.match_table is not None:
        lines += ["", f"Per-item matches ({report.match_table.num_rows}): `{reports.MATCHES.name}`."]
    for name in report.figures:
        lines += ["", f"![{name}]({name}.png)"]
    with atomic_directory(out or report.out, overwrite=True) as tmp:
        reports.REPORT_JSON.write(clean, tmp)
        reports.REPORT_MD.path(tmp).write_text("\n".join(lines) + "\n")
        if report.match_table is not None:
            reports.MATCHES.write(report.match_table, tmp)
        for name, draw in report.figures.items():
            save(draw(), tmp / f"{name}.png", dpi=110)
    return clean
