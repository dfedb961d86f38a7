"""What every `semmap eval TASK` writes into PRED/eval/TASK/ (docs/artifacts.md, "Evaluation reports"):
report.json (stable, nested keys that cron jobs and dashboards read), report.md and, for the evaluations
that match items one to one (detections, floor plan), matches.parquet: one row per judged item."""

from __future__ import annotations

import pyarrow as pa

from pipelines.io.tables import FileName, JsonDoc, Table

EVAL_DIR = "eval"  # PRED/eval/TASK/
REPORT_JSON = JsonDoc("report.json", indent=2)
REPORT_MD = FileName("report.md")
# Each prediction↔truth pair and each unmatched item on either side; `outcome` says which (the counts
# of report.json are its rows' counts). Columns a task has no use for are null.
MATCHES = Table(
    "matches.parquet",
    schema=pa.schema([
        pa.field("element", pa.string(), nullable=False),
        pa.field("frame", pa.int64(), nullable=True),
        pa.field("pred", pa.int64(), nullable=True),
        pa.field("truth", pa.int64(), nullable=True),
        pa.field("score", pa.float64(), nullable=True),
        pa.field("iou", pa.float64(), nullable=True),
        pa.field("distance_m", pa.float64(), nullable=True),
        pa.field("outcome", pa.string(), nullable=False),
    ]),
)  # fmt: skip
