"""The `import` stage: a dataset folder of one format (pipelines.io.importers.IMPORTERS) → a scan folder,
through the importer's `open_source` and common.import_scan. `semmap import` and the runner's import
entry both run it; the runner records it in OUT/import/ (the scan folder stays a plain scan) and skips
it when up to date."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pipelines.io.artifacts import StageOutput
from pipelines.io.importers import IMPORTERS
from pipelines.io.importers.common import INPUTS, OUTPUTS, ImportOptions, import_scan
from pipelines.io.stage import Progress, StageResult

STAGE = "import"
__all__ = ["INPUTS", "OUTPUTS", "STAGE", "Inputs", "run"]


@dataclass(frozen=True)
class Inputs:
    """The dataset folder `source`, its `format` (a key of IMPORTERS) and the frame selection and pose
    options every importer takes; the format's own keys are the stage's configuration."""

    source: Path
    format: str
    options: ImportOptions = field(default_factory=ImportOptions)


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict[str, Any],
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
    manifest_root: Path | None = None,
) -> StageResult:
    """Import `inputs.source` into the scan folder `out_dir`; counts as import_scan's, timings_s the total.

    Without `manifest_root` (`semmap import`), `force` is whether an existing `out_dir` may be replaced.
    With it (a pipeline's OUT), the run is recorded in manifest_root/import/: skipped when the source
    folder, the format, the options and `config` are unchanged and `out_dir` still exists; redone
    otherwise and with `force` (replacing `out_dir`)."""
    source, dst = Path(inputs.source), Path(out_dir)
    importer = IMPORTERS[inputs.format]
    if manifest_root is None:
        t0 = time.perf_counter()
        src = importer.open_source(source, config)
        counts = import_scan(src, dst, inputs.options, progress, strict=strict, force=force)
        return StageResult(STAGE, dst, counts, {"total": round(time.perf_counter() - t0, 3)})
    force = force or not dst.is_dir()
    fingerprint = {"format": inputs.format, **asdict(inputs.options), **config}
    with StageOutput(manifest_root, STAGE, fingerprint, inputs=[source], force=force) as st:
        if not st.up_to_date:
            src = importer.open_source(source, config)
            st.counts.update(import_scan(src, dst, inputs.options, progress, strict=strict, force=True))
    return st.result
