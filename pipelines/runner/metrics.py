"""The numbers of an evaluation report that go into the history, and which way each one is better.

Direction comes from the metric's name, the report keys being stable and named by what they measure
(docs/batch.md lists the rules): scores (f1, ap, precision, recall, accuracy) are better higher;
errors, rates, entropies and failures better lower; counts, times and consistency figures (NEES) are
kept in the history but judged by neither (times are not stable on shared machines).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from eval.report import flatten
from pipelines.io.tables.reports import REPORT_JSON

# Report sections that are not metrics: the configuration, the inputs, per-class breakdowns, details.
_NOT_METRICS = ("config", "pred", "gt", "per_class", "flips")
_HIGHER = re.compile(r"^(f1|ap|precision|recall|accuracy|class_accuracy|changed_handled)(_.+)?$")
_LOWER = re.compile(r"(error|mae|_rate|entropy|false_removals|^failed$)")
_NEUTRAL = re.compile(r"^(counts\.|time|.*_s$)|(^|\.)nees")


def report_metrics(report: dict[str, Any]) -> dict[str, float]:
    """The finite numbers of a report as dotted keys (booleans and non-metric sections left out)."""
    out = {}
    for key, value in flatten(report):
        if key.split(".")[0] in _NOT_METRICS or isinstance(value, bool):
            continue
        if isinstance(value, int | float) and math.isfinite(value):
            out[key] = float(value)
    return out


def read_report_metrics(stage_dir: Path) -> dict[str, float]:
    """report_metrics of STAGE_DIR/report.json."""
    return report_metrics(json.loads(REPORT_JSON.path(stage_dir).read_text()))


def direction(metric: str) -> int:
    """+1 when higher is better, -1 when lower is better, 0 when neither is judged."""
    if _NEUTRAL.search(metric):
        return 0
    leaf = metric.rsplit(".", 1)[-1]
    if _HIGHER.match(leaf):
        return 1
    return -1 if _LOWER.search(leaf) else 0
