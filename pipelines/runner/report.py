"""`semmap report HISTORY OUT`: the history as report.md and a static, self-contained report.html (the
same sections; figures as PNG files beside the Markdown and inlined into the HTML), written atomically.

Sections: the latest run (failures with their errors), its changes against the previous run (the
regressions beyond the tolerance first), the latest values per scan of each stage's headline metrics
(with, from the second run on, the figure of each over runs and per scan), the time per stage, the
pictures each scan's stages and evaluations drew in the latest run (linked, not copied, from the scan's
output folder the history records), and every run.
"""

from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from pipelines.io.atomic import atomic_directory
from pipelines.io.tables.reports import EVAL_DIR
from pipelines.runner.metrics import direction
from pipelines.runner.plots import metric_figure, run_labels, time_figure
from pipelines.runner.registry import STAGES
from pipelines.runner.regression import Comparison, compare, runs_in_order
from pipelines.runner.run import RUN_STAGE

REPORT_MD, REPORT_HTML = "report.md", "report.html"
_TOP_CHANGES = 15
# A scan's pictures, relative to its output folder: each stage's and each evaluation's PNGs.
_PICTURES = ("*/*.png", f"{EVAL_DIR}/*/*.png")


@dataclass
class Block:
    """One piece of the report: a heading, a paragraph, a table or a figure."""

    kind: str  # h2 | h3 | p | table | figure | pictures
    text: str = ""  # a figure's file name (without .png)
    caption: str = ""  # pictures: rows are (caption, link) of each picture
    header: list[str] = field(default_factory=list)
    rows: list[list[Any]] = field(default_factory=list)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "—" if pd.isna(v) else f"{v:.4g}"
    return "—" if v is None else str(v)


def registry_stage(entry: str) -> str | None:
    """The registry stage a history's entry name runs: the stage itself, or for a further entry named
    after it (`eval-objects-voxels` of `eval-objects`: pipeline_file.py) the longest stage name it
    extends with `-`; None when no stage fits (the history does not record an entry's `stage = …`)."""
    if entry in STAGES:
        return entry
    found = [name for name in STAGES if entry.startswith(f"{name}-")]
    return max(found, key=len) if found else None


def headline(stage: str, metrics: list[str]) -> list[str]:
    """The metrics of `stage` (a pipeline entry) a report tabulates and plots: its registry stage's
    headline keys where it has them, else every judged metric."""
    found = registry_stage(stage)
    keys = STAGES[found].headline if found is not None else ()
    return [m for m in keys if m in metrics] if keys else [m for m in metrics if direction(m) != 0]


def build(
    history: pd.DataFrame, comparison: Comparison, figures: dict[str, Any], out: Path = Path(".")
) -> list[Block]:
    """The report's blocks; `figures` receives name → matplotlib Figure for every figure block. Charts
    over runs need two runs: a history of one run gets its values as tables only. Picture links are
    relative to `out`, where the report goes."""
    runs = runs_in_order(history)
    labels = run_labels(runs, history)
    latest = history[history["run_id"] == runs[-1]]
    first = latest.iloc[0]
    failed = latest[(latest["stage"] == RUN_STAGE) & (latest["metric"] == "failed") & (latest["value"] > 0)]
    n_scans = latest["scan"].nunique()
    over_runs = len(runs) > 1
    blocks = [
        Block("h2", "Latest run"),
        Block(
            "p",
            f"Run {first['run_id']} of {first['time']:%Y-%m-%d %H:%M} UTC, semmap {first['git_revision']}: "
            f"{n_scans} scans, {len(failed)} failed. "
            + (
                f"{len(runs)} runs in the history."
                if over_runs
                else "The first run: charts over runs start with the second."
            ),
        ),
    ]
    if len(failed):
        blocks.append(
            Block("table", header=["failed scan", "error"], rows=failed[["scan", "error"]].values.tolist())
        )
    blocks += _changes(comparison)
    metrics = history[history["stage"] != RUN_STAGE]
    for stage, rows in metrics[metrics["metric"] != "time_s"].groupby("stage", sort=False):
        keys = headline(str(stage), sorted(rows["metric"].unique()))
        if not keys:
            continue
        blocks.append(Block("h2", f"{stage}"))
        now = rows[rows["run_id"] == runs[-1]].pivot_table(index="scan", columns="metric", values="value")
        blocks.append(
            Block(
                "table",
                header=["scan", *keys],
                rows=[
                    [scan, *(now.at[scan, k] if k in now.columns else None for k in keys)]
                    for scan in now.index
                ],
            )
        )
        for key in keys if over_runs else ():
            name = f"{stage}__{key}".replace(".", "_")
            figures[name] = metric_figure(rows[rows["metric"] == key], runs, labels, f"{stage} {key}")
            blocks.append(Block("figure", name, caption=f"{stage} {key}"))
    times = metrics[metrics["metric"] == "time_s"]
    if len(times):
        blocks.append(Block("h2", "Time per stage"))
        if over_runs:
            figures["time_per_stage"] = time_figure(times, runs, labels)
            blocks.append(Block("figure", "time_per_stage", caption="time per stage"))
        else:
            now = times.pivot_table(index="scan", columns="stage", values="value")
            header = [str(c) for c in now.columns]
            rows = [[scan, *now.loc[scan].tolist()] for scan in now.index]
            blocks.append(Block("table", header=["scan", *(f"{h} (s)" for h in header)], rows=rows))
    blocks += _pictures(latest, out)
    blocks += [
        Block("h2", "Runs"),
        Block(
            "table",
            header=["run", "time (UTC)", "git revision", "scans", "failed"],
            rows=_runs(history, runs),
        ),
    ]
    return blocks


def scan_pictures(scan_out: Path) -> list[Path]:
    """The PNGs a scan's stages, then its evaluations, wrote into its output folder."""
    return [p for pattern in _PICTURES for p in sorted(scan_out.glob(pattern))]


def _pictures(latest: pd.DataFrame, out: Path) -> list[Block]:
    """Per scan of the latest run, its pictures, linked relative to the report's folder `out`."""
    blocks = [Block("h2", "Pictures of the latest run")]
    folders = latest.groupby("scan", sort=True)["out"].first()
    for scan, folder in folders.items():
        blocks.append(Block("h3", str(scan)))
        found = scan_pictures(Path(folder)) if isinstance(folder, str) else []
        if not found:
            where = f"in {folder}" if isinstance(folder, str) else "(the history does not record its output)"
            blocks.append(Block("p", f"No pictures {where}."))
            continue
        rows = [[str(p.relative_to(folder)), os.path.relpath(p, out.resolve())] for p in found]
        blocks.append(Block("pictures", rows=rows))
    return blocks


def _changes(comparison: Comparison) -> list[Block]:
    if comparison.previous is None:
        return [Block("h2", "Changes"), Block("p", "Only one run: nothing to compare yet.")]
    tol = comparison.tolerance
    out = [
        Block("h2", f"Changes against run {comparison.previous}"),
        Block(
            "p",
            "`worse` is how much a metric fell (in its units; negative: it improved)"
            + (f"; a regression is worse than {tol:g}." if tol is not None else "."),
        ),
    ]
    header = ["scan", "stage", "metric", "previous", "latest", "worse"]
    if tol is not None:
        reg = comparison.regressions
        out.append(Block("p", f"**{len(reg)} regression(s).**" if len(reg) else "No regression."))
        if len(reg):
            out.append(Block("table", header=header, rows=reg[header].values.tolist()))
    changed = comparison.changes[comparison.changes["worse"].abs() > 0]
    top = changed.reindex(changed["worse"].abs().sort_values(ascending=False).index).head(_TOP_CHANGES)
    out.append(
        Block("p", f"Largest changes ({len(changed)} metrics changed):" if len(top) else "No metric changed.")
    )
    if len(top):
        out.append(Block("table", header=header, rows=top[header].values.tolist()))
    return out


def _runs(history: pd.DataFrame, runs: list[str]) -> list[list[Any]]:
    rows = []
    for run in reversed(runs):
        part = history[history["run_id"] == run]
        fails = part[(part["stage"] == RUN_STAGE) & (part["metric"] == "failed")]["value"].sum()
        rows.append(
            [
                run,
                f"{part['time'].iloc[0]:%Y-%m-%d %H:%M}",
                part["git_revision"].iloc[0],
                part["scan"].nunique(),
                int(fails),
            ]
        )
    return rows


def render_markdown(blocks: list[Block], title: str) -> str:
    lines = [f"# {title}", ""]
    for b in blocks:
        if b.kind in ("h2", "h3"):
            lines += [f"{'#' * int(b.kind[1])} {b.text}", ""]
        elif b.kind == "pictures":
            lines += [" ".join(f"[![{c}]({link})]({link})" for c, link in b.rows), ""]
        elif b.kind == "p":
            lines += [b.text, ""]
        elif b.kind == "table":
            lines += ["| " + " | ".join(b.header) + " |", "|---" * len(b.header) + "|"]
            lines += ["| " + " | ".join(_fmt(v).replace("|", r"\|") for v in row) + " |" for row in b.rows]
            lines.append("")
        else:
            lines += [f"![{b.caption}]({b.text}.png)", ""]
    return "\n".join(lines)


# Wide tables wrap their headers (after dots and underscores, see _breakable) and long cells to the page
# width, and scroll only when even wrapped they are wider; long paths in titles wrap anywhere; pictures
# sit two to a row.
_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1,h2,h3,p,figcaption{overflow-wrap:anywhere}
table{display:block;max-width:100%;overflow-x:auto;border-collapse:collapse;margin:.5em 0 1.5em;
font-size:13px}
td,th{border:1px solid #ccc;padding:3px 8px;overflow-wrap:break-word}th{background:#f0f0f0}
td{text-align:right}td:first-child{text-align:left}img{max-width:100%}
h2{border-bottom:1px solid #ddd;padding-bottom:4px}
.pics{display:flex;flex-wrap:wrap;gap:12px}.pic{margin:0;flex:1 1 calc(50% - 12px);max-width:calc(50% - 6px)}
.pic img{width:100%;border:1px solid #ddd}.pic figcaption{font-size:12px;color:#555}"""


def _breakable(text: str) -> str:
    """A header with line-break opportunities after its dots and underscores (`walls.f1_50`), where a
    narrow column may wrap it."""
    return text.replace(".", ".<wbr>").replace("_", "_<wbr>")


def render_html(blocks: list[Block], title: str, pngs: dict[str, bytes]) -> str:
    esc = html.escape
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
        f"<style>{_CSS}</style></head><body><h1>{esc(title)}</h1>",
    ]
    for b in blocks:
        if b.kind in ("h2", "h3"):
            parts.append(f"<{b.kind}>{esc(b.text)}</{b.kind}>")
        elif b.kind == "pictures":
            parts.append("<div class='pics'>")
            for caption, link in b.rows:
                href = esc(Path(link).as_posix(), quote=True)
                parts.append(
                    f"<figure class='pic'><a href='{href}'><img src='{href}' alt='{esc(caption)}'></a>"
                    f"<figcaption>{esc(caption)}</figcaption></figure>"
                )
            parts.append("</div>")
        elif b.kind == "p":
            text = esc(b.text).replace("**", "")
            parts.append(f"<p>{text}</p>")
        elif b.kind == "table":
            head = "".join(f"<th>{_breakable(esc(h))}</th>" for h in b.header)
            body = "".join(
                "<tr>" + "".join(f"<td>{esc(_fmt(v))}</td>" for v in row) + "</tr>" for row in b.rows
            )
            parts.append(f"<table><tr>{head}</tr>{body}</table>")
        else:
            data = base64.b64encode(pngs[b.text]).decode()
            parts.append(f"<figure><img alt='{esc(b.caption)}' src='data:image/png;base64,{data}'></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_history_report(
    history: pd.DataFrame, out: str | Path, tolerance: float | None, source: str
) -> Comparison:
    """Write OUT/report.md, OUT/report.html and OUT/*.png for `history` (read from `source`); returns
    the comparison of its last two runs (the caller decides the exit code)."""
    comparison = compare(history, tolerance)
    figures: dict[str, Any] = {}
    blocks = build(history, comparison, figures, Path(out))
    title = f"semmap history: {source}"
    with atomic_directory(out, overwrite=True) as tmp:
        pngs = {}
        for name, fig in figures.items():
            fig.savefig(tmp / f"{name}.png", dpi=90)
            pngs[name] = (tmp / f"{name}.png").read_bytes()
        (tmp / REPORT_MD).write_text(render_markdown(blocks, title) + "\n")
        (tmp / REPORT_HTML).write_text(render_html(blocks, title, pngs))
    return comparison
