"""The `import` stage: a dataset folder of one format (pipelines.io.importers.IMPORTERS) → a scan folder,
through the importer's `open_source` and common.import_scan. `semmap import` and the runner's import
entry both run it; the runner records it in OUT/import/ (the scan folder stays a plain scan) and skips
it when up to date."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from pipelines.io.artifacts import StageOutput
from pipelines.io.importers import IMPORTERS
from pipelines.io.importers.common import INPUTS, OUTPUTS, ImportOptions, import_scan
from pipelines.io.stage import Progress, StageResult

STAGE = "import"
__all__ = ["INPUTS", "OUTPUTS", "STAGE", "run"]


def run(
    source: Path,
    fmt: str,
    dst: Path,
    config: dict[str, Any],
    options: ImportOptions,
    progress: Progress | None = None,
    *,
    manifest_root: Path | None = None,
    record: dict[str, Any] | None = None,
    force: bool = False,
) -> StageResult:
    """Import the dataset folder `source` of format `fmt` into the scan folder `dst`; counts as
    import_scan's, timings_s the total.

    With `manifest_root` (a pipeline's OUT), the run is recorded in manifest_root/import/: skipped when
    the source folder, `record` (the keys of the pipeline entry) and `config` are unchanged and `dst`
    still exists; redone otherwise and with `force` (`options.force` is whether `dst` may be replaced)."""
    source, dst = Path(source), Path(dst)
    if manifest_root is None:
        t0 = time.perf_counter()
        counts = import_scan(IMPORTERS[fmt].open_source(source, config), dst, options, progress)
        return StageResult(STAGE, dst, counts, {"total": round(time.perf_counter() - t0, 3)})
    force = force or not dst.is_dir()
    fingerprint = {**(record or {}), **config}
    with StageOutput(manifest_root, STAGE, fingerprint, inputs=[source], force=force) as st:
        if not st.up_to_date:
            st.counts.update(import_scan(IMPORTERS[fmt].open_source(source, config), dst, options, progress))
    return st.result
