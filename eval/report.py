"""Writing an evaluation report into PRED/eval/TASK/: report.json, report.md and plots (generic: every
`semmap eval` task uses it)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from pipelines.draw import save
from pipelines.io.tables import reports

REPORT_JSON, REPORT_MD = reports.REPORT_JSON.name, reports.REPORT_MD.name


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


def write_report(
    out_dir: Path,
    task: str,
    report: Mapping[str, Any],
    figures: Mapping[str, Figure] = (),
    notes: str = "",
    tables: Sequence[str] = (),
) -> dict[str, Any]:
    """Write report.json (the report, NaN as null), report.md (a key/value table) and one PNG per figure;
    returns the cleaned report.

    `tables` names top-level keys whose value maps row names to rows of columns (a per-class table):
    report.md draws them as tables of their own after the key/value table.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    clean = _clean(dict(report))
    (out_dir / REPORT_JSON).write_text(json.dumps(clean, indent=2) + "\n")
    lines = [f"# {task} evaluation", ""]
    if notes:
        lines += [notes, ""]
    lines += ["| metric | value |", "|---|---|"]
    lines += [
        f"| `{k}` | {_fmt(v)} |" for k, v in flatten({k: v for k, v in clean.items() if k not in tables})
    ]
    for name in tables:
        lines += _table(name, clean.get(name) or {})
    for name in figures:
        lines += ["", f"![{name}]({name}.png)"]
    (out_dir / REPORT_MD).write_text("\n".join(lines) + "\n")
    for name, fig in dict(figures).items():
        save(fig, out_dir / f"{name}.png", dpi=110)
    return clean
