"""The history's figures: each metric over runs (a line per scan and their mean) beside its value per scan
in the latest run, and every stage's time over runs."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from pipelines.draw import Key, legend

_NAMED_SCANS = 10  # up to this many scans, the legend names each scan's line
_SCAN_GREY = "0.6"


def run_labels(runs: list[str], history: pd.DataFrame) -> list[str]:
    """Each run's start time as an axis label."""
    times = history.groupby("run_id")["time"].min()
    return [f"{times[r]:%m-%d %H:%M}" for r in runs]


def metric_figure(rows: pd.DataFrame, runs: list[str], labels: list[str], title: str) -> Figure:
    """Left: the metric over runs, per scan (thin) and the mean over scans (bold); right: per scan in
    the latest run that has it."""
    fig = Figure(figsize=(9.0, 3.2), layout="constrained")
    over, per_scan = fig.subplots(1, 2, width_ratios=[3, 2])
    index = {r: i for i, r in enumerate(runs)}
    x = rows["run_id"].map(index)
    named = rows["scan"].nunique() <= _NAMED_SCANS  # else every scan's line is grey
    for scan, part in rows.assign(x=x).groupby("scan"):
        part = part.sort_values("x")
        over.plot(part["x"], part["value"], marker=".", lw=0.8, alpha=0.6, label=str(scan),
                  color=None if named else _SCAN_GREY)  # fmt: skip
    mean = rows.assign(x=x).groupby("x")["value"].mean()
    over.plot(mean.index, mean.values, color="black", lw=2.2, marker="o", label="mean")
    over.set_xticks(range(len(runs)), labels, rotation=30, fontsize=7)
    over.set_title(title, fontsize=9)
    over.grid(alpha=0.3)
    if named:
        over.legend(fontsize=6, ncols=2)
    else:  # too many scans to name: say what a thin and a bold line are
        legend(over, [Key("one scan", "line", {"color": _SCAN_GREY, "lw": 0.8}),
                      Key("mean over scans", "line", {"color": "black", "lw": 2.2, "marker": "o"})],
               inside="best")  # fmt: skip
    last = rows[rows["run_id"] == max(rows["run_id"].unique(), key=index.__getitem__)]
    last = last.groupby("scan")["value"].last()
    per_scan.barh(np.arange(len(last)), last.values, color="tab:blue")
    per_scan.set_yticks(np.arange(len(last)), [str(s) for s in last.index], fontsize=7)
    per_scan.set_title("latest run, per scan", fontsize=9)
    per_scan.grid(axis="x", alpha=0.3)
    return fig


def time_figure(times: pd.DataFrame, runs: list[str], labels: list[str]) -> Figure:
    """Seconds per stage (mean over scans, skipped stages included at their recorded time) over runs."""
    fig = Figure(figsize=(9.0, 3.2), layout="constrained")
    ax = fig.subplots()
    index = {r: i for i, r in enumerate(runs)}
    for stage, part in times.groupby("stage"):
        mean = part.groupby(part["run_id"].map(index))["value"].mean()
        ax.plot(mean.index, mean.values, marker="o", label=str(stage))
    ax.set_xticks(range(len(runs)), labels, rotation=30, fontsize=7)
    ax.set_ylabel("s (mean over scans)")
    ax.set_title("time per stage", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncols=3)
    return fig
