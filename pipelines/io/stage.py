"""What every stage shares: its call shape, its result object and the progress interface the CLI plugs into.

Every stage module (`<stage>_stage.py`) declares the artifact kinds it reads and writes (`INPUTS`,
`OUTPUTS`: pipelines/io/inputs.py), an `Inputs` frozen dataclass holding what it reads, opened and typed
(a `Scan`, a `DetectionsSource`, a stage folder's path; optional ones None), and one function:

    run(inputs: Inputs, out_dir: Path, config: dict, progress: Progress | None = None, *,
        strict: bool = False, force: bool = False) -> StageResult

`out_dir` is the OUT the stage writes its folder (`STAGE`) into; for a stage whose output is a whole scan
(synth, import, refine-poses) it is that scan folder. `strict` fails on the first broken frame instead of
skipping it; `force` redoes an up-to-date run. The CLI passes a rich progress bar, the Python API a silent
one by default; the commands and the runner's adapters (pipelines/runner/stages.py) only build `Inputs`,
call `run` and render its result.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

log = logging.getLogger("semmap")

# A terminal, a --json summary and a manifest show this many warnings; the rest are only counted there,
# and the full list goes to the stage folder's WARNINGS_FILE (a scan with thousands of broken frames
# must not print thousands of lines).
SHOWN_WARNINGS = 20
WARNINGS_FILE = "warnings.txt"


class Progress(Protocol):
    """Progress reporting for long frame loops."""

    def start(self, total: int | None, description: str) -> None: ...
    def advance(self, n: int = 1) -> None: ...
    def warn(self, message: str) -> None: ...
    def finish(self) -> None: ...


class SilentProgress:
    """Progress that shows nothing; warnings still go to the log."""

    def start(self, total: int | None, description: str) -> None:
        pass

    def advance(self, n: int = 1) -> None:
        pass

    def warn(self, message: str) -> None:
        log.warning(message)

    def finish(self) -> None:
        pass


@dataclass
class StageResult:
    """What a stage reports: where it wrote, what it counted, how long it took, whether it was skipped."""

    stage: str
    out_dir: Path
    counts: dict[str, Any] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    skipped: bool = False
    warnings: list[str] = field(default_factory=list)
    warnings_total: int | None = None
    warnings_file: Path | None = None

    @property
    def total_warnings(self) -> int:
        """All the warnings of the run: `warnings` holds every one of a fresh run, but only the first
        SHOWN_WARNINGS of one read back from a manifest, whose total is `warnings_total`."""
        return len(self.warnings) if self.warnings_total is None else self.warnings_total

    def to_json(self) -> dict[str, Any]:
        return {
            "stage": self.stage,
            "out_dir": str(self.out_dir),
            "counts": self.counts,
            "timings_s": self.timings_s,
            "skipped": self.skipped,
            "warnings": self.warnings[:SHOWN_WARNINGS],
            "warnings_total": self.total_warnings,
            "warnings_file": None if self.warnings_file is None else str(self.warnings_file),
        }
