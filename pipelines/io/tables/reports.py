"""What every `semmap eval TASK` writes into PRED/eval/TASK/ (docs/eval.md): report.json (stable,
nested keys that cron jobs and dashboards read) and report.md."""

from __future__ import annotations

from pipelines.io.tables import FileName, JsonDoc

EVAL_DIR = "eval"  # PRED/eval/TASK/
REPORT_JSON = JsonDoc("report.json", indent=2)
REPORT_MD = FileName("report.md")
