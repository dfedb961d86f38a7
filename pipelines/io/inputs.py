"""What a stage reads, declared: artifact kinds, and the detections source a stage was pointed at.

A stage module declares `INPUTS` (a tuple of `Input`) and `OUTPUTS` (the kinds it writes); the runner
orders a pipeline from these declarations alone (producer of a kind before its consumers) and hands a
stage the folder of the producer that ran, or lets the stage fall back to the scan's own artifact.

Kinds: `scan` (the working scan folder: SOURCE, or the latest scan a stage wrote, import's OUT/scan or
refine-poses' OUT/poses) and `scan.<name>` live in the scan (`scan.detections`: its detections.parquet +
masks/); every other kind is a stage folder OUT/<folder> (`detections`: the refined detections of
refine-detections, `floorplan`, `objects`, `places`, `views`, `localize_map`, `localize`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipelines.errors import BadInputError
from pipelines.io.scan_format import DETECTIONS_PARQUET
from pipelines.io.tables.scan import REFINE_DIR

SCAN = "scan"
SCAN_DETECTIONS = "scan.detections"
DETECTIONS = REFINE_DIR  # OUT/detections/ (refine-detections)


def in_scan(kind: str) -> bool:
    """Whether artifacts of `kind` live in the working scan (else in their producer's OUT/<folder>)."""
    return kind == SCAN or kind.startswith(SCAN + ".")


@dataclass(frozen=True)
class Input:
    """One artifact kind a stage reads. `optional`: the stage runs without it; `fallback`: the kind read
    when no stage of the pipeline writes `kind` (refined detections → the scan's own; the stage's
    command names an explicit folder with an option, `--detections`)."""

    kind: str
    optional: bool = False
    fallback: str | None = None


# objects (both backends) and floorplan: refined detections when a stage wrote them, else the scan's
DETECTIONS_INPUT = Input(DETECTIONS, optional=True, fallback=SCAN_DETECTIONS)


@dataclass(frozen=True)
class DetectionsSource:
    """A detections table and the folder its mask paths are relative to (docs/detections-format.md):
    the scan itself, or OUT/detections/ of refine-detections, whose masks/ lie beside its table."""

    table: Path

    @property
    def root(self) -> Path:
        """The folder the table's `mask` paths are relative to."""
        return self.table.parent

    def mask_path(self, rel: str) -> Path:
        return self.root / rel

    @classmethod
    def of_scan(cls, scan_root: Path) -> DetectionsSource:
        return cls(Path(scan_root) / DETECTIONS_PARQUET)

    @classmethod
    def locate(cls, path: str | Path) -> DetectionsSource:
        """The detections at `path`: a folder holding detections.parquet (OUT/detections, a scan) or an
        OUT holding detections/; BadInputError naming `path` otherwise."""
        path = Path(path)
        for folder in (path, path / DETECTIONS):
            if (folder / DETECTIONS_PARQUET).is_file():
                return cls(folder / DETECTIONS_PARQUET)
        raise BadInputError(
            path, f"no {DETECTIONS_PARQUET} here nor in {DETECTIONS}/ (give OUT/detections or its OUT)"
        )

    @classmethod
    def resolve(cls, given: str | Path | DetectionsSource | None, scan_root: Path) -> DetectionsSource:
        """`given` located (a source is kept as is), or the scan's own detections when None."""
        if isinstance(given, DetectionsSource):
            return given
        return cls.of_scan(scan_root) if given is None else cls.locate(given)

    def artifact(self) -> Path | None:
        """How a manifest's `artifacts` names the source: the table, None when there is none."""
        return self.table if self.table.is_file() else None
