"""What a stage adapter gets from the runner: the scan being processed, where outputs go, how to behave."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.io.stage import Progress, SilentProgress

IMPORTED_SCAN = "scan"  # OUT/scan/: the working scan when the pipeline imports its source


@dataclass
class RunContext:
    """One scan's run: SOURCE (a scan folder, or a dataset folder when the pipeline imports), OUT, the
    names of the pipeline's stages, the stage flags, and the OUT folder of each artifact kind a stage
    of the pipeline writes (Pipeline.folders)."""

    source: Path
    out: Path
    stages: frozenset[str]
    progress: Progress = field(default_factory=SilentProgress)
    force: bool = False
    strict: bool = False
    folders: Mapping[str, str] = field(default_factory=dict)

    def upstream(self, kind: str) -> Path | None:
        """OUT/<folder> of the pipeline's stage writing `kind`, None when none does (the reading stage
        then falls back to the scan's own artifact, as its Input declares)."""
        folder = self.folders.get(kind)
        return None if folder is None else self.out / folder

    @property
    def scan_root(self) -> Path:
        """The scan the stages read: OUT/scan/ when the pipeline imports its source, else SOURCE."""
        return self.out / IMPORTED_SCAN if "import" in self.stages else self.source
