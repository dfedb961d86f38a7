"""What a stage adapter gets from the runner: one pipeline entry's inputs resolved to paths, where its
outputs go, how to behave."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.io.inputs import SCAN
from pipelines.io.stage import Progress, SilentProgress


@dataclass(frozen=True)
class RunContext:
    """One entry of a pipeline on one scan: SOURCE (the scan, or the dataset folder an `import` reads),
    OUT, `root` (OUT, or OUT/<entry> for a further entry of a stage: the stage writes root/<its folder>),
    `folder` (where its outputs go; None for a stage writing into the working scan), `inputs` (each kind
    it reads → the folder of the entry that wrote it; `scan` → the working scan), and the stage flags."""

    source: Path
    out: Path
    root: Path
    folder: Path | None
    inputs: Mapping[str, Path]
    progress: Progress = field(default_factory=SilentProgress)
    force: bool = False
    strict: bool = False

    def upstream(self, kind: str) -> Path | None:
        """The folder of the pipeline's entry writing `kind`, None when none does (the reading stage then
        falls back to the scan's own artifact, as its Input declares)."""
        return self.inputs.get(kind)

    @property
    def scan_root(self) -> Path:
        """The working scan: the latest `scan` output before this entry (import, refine-poses), else
        SOURCE."""
        return self.inputs[SCAN]
