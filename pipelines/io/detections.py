"""Read and write `detections.parquet` (docs/detections-format.md) as numpy columns.

One contract for every producer and consumer of detections: detector runners (`semmap detect`), the
spatio-temporal refinement (which adds the optional `track` and `source_det` columns), importers of
detection-only datasets, the object stages and `semmap eval detections`.

    dets = read_detections(DETECTIONS.path(scan.root), n_labels=len(scan.meta.labels))
    for frame, rows in dets.by_frame().items():
        things = dets.select(rows[dets.kind[rows] == "thing"])
    write_detections(DETECTIONS.path(out), dets)

The table's name, schema and column types are DETECTIONS of pipelines/io/tables/scan.py; mask files are
named and encoded by pipelines/io/masks.py. An empty `mask` string means the detection has no mask
(detection-only input such as YOLO text files).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.errors import BadInputError
from pipelines.io.scan_format import check_stored_paths
from pipelines.io.tables.scan import DETECTIONS, FRAMES

THING, STUFF = "thing", "stuff"
NO_MASK = ""
NO_TRACK = -1  # `track` of a row no track claims; `source_det` of a re-proposed (not detected) row
# Optional columns written by `semmap refine-detections` (int32, after the required ones).
REFINE_COLUMNS = ("track", "source_det")
# float32 rounding of a probability or score computed as a product or a normalized vector
_UNIT_TOL = 1e-5


@dataclass
class Detections:
    """The rows of a detections table, column by column (N rows, K+1 probability entries)."""

    frame: np.ndarray  # (N,) int32
    det: np.ndarray  # (N,) int32, numbered within the frame
    label: np.ndarray  # (N,) object: argmax label, `other`, or the stuff class
    label_index: np.ndarray  # (N,) int32: 0…K−1 a label, K `other`, −1 stuff
    score: np.ndarray  # (N,) float32
    probs: np.ndarray  # (N, K+1) float32
    box: np.ndarray  # (N, 4) float32: x0, y0, x1, y1 in pixel-edge coordinates
    mask: np.ndarray  # (N,) object: mask PNG path relative to the table's folder, NO_MASK when none
    kind: np.ndarray  # (N,) object: THING or STUFF
    track: np.ndarray | None = field(default=None)  # (N,) int32, refine output only
    source_det: np.ndarray | None = field(default=None)  # (N,) int32, refine output only

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def n_entries(self) -> int:
        """K + 1: the labels of the scan plus `other`."""
        return self.probs.shape[1]

    def select(self, rows: np.ndarray) -> Detections:
        """The rows given by an index or boolean array, in that order."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return Detections(**{k: (None if v is None else v[rows]) for k, v in values.items()})

    def by_frame(self) -> dict[int, np.ndarray]:
        """Row indices of each frame, frames ascending, rows in table order."""
        order = np.argsort(self.frame, kind="stable")
        frames, starts = np.unique(self.frame[order], return_index=True)
        return {int(f): rows for f, rows in zip(frames, np.split(order, starts[1:]), strict=True)}

    @classmethod
    def empty(cls, n_entries: int, refined: bool = False) -> Detections:
        """A table with no rows and K + 1 = `n_entries` probability entries."""

        def ints() -> np.ndarray:
            return np.zeros(0, np.int32)

        def objects() -> np.ndarray:
            return np.zeros(0, object)

        return cls(
            frame=ints(),
            det=ints(),
            label=objects(),
            label_index=ints(),
            score=np.zeros(0, np.float32),
            probs=np.zeros((0, n_entries), np.float32),
            box=np.zeros((0, 4), np.float32),
            mask=objects(),
            kind=objects(),
            track=ints() if refined else None,
            source_det=ints() if refined else None,
        )

    @classmethod
    def concat(cls, parts: list[Detections], n_entries: int) -> Detections:
        """Rows of all parts in order (an empty list gives an empty table)."""
        if not parts:
            return cls.empty(n_entries)
        values = {}
        for f in fields(cls):
            cols = [getattr(p, f.name) for p in parts]
            values[f.name] = None if any(c is None for c in cols) else np.concatenate(cols)
        return cls(**values)


def read_detections(path: Path, n_labels: int | None = None) -> Detections:
    """Load a detections table; BadInputError names the file when it is unreadable or malformed, and
    the row when one has unusable values (rows_problem) or a mask path that leaves the table's folder.

    `n_labels` (K, the scan's label count) checks the probability length; K values are padded with a
    zero `other` entry so every consumer sees K + 1.
    """
    table = DETECTIONS.read(path, unreadable="unreadable detections")
    n = table.num_rows
    probs_col = table.column("probs").combine_chunks()
    lengths = set(np.diff(probs_col.offsets.to_numpy()).tolist()) if n else set()
    if len(lengths) > 1:
        raise BadInputError(path, f"probs have different lengths: {sorted(lengths)}")
    k1 = lengths.pop() if lengths else (n_labels + 1 if n_labels is not None else 1)
    if n_labels is not None and k1 not in (n_labels, n_labels + 1):
        raise BadInputError(path, f"probs must have {n_labels} or {n_labels + 1} values, got {k1}")
    probs = probs_col.flatten().to_numpy(zero_copy_only=False).astype(np.float32).reshape(n, k1)
    if n_labels is not None and k1 == n_labels:
        probs = np.hstack([probs, np.zeros((n, 1), np.float32)])
    box = table.column("box").combine_chunks().flatten().to_numpy(zero_copy_only=False)
    if box.size != 4 * n:
        raise BadInputError(path, "every box must have 4 values")

    def ints(name: str) -> np.ndarray:
        return table.column(name).to_numpy(zero_copy_only=False).astype(np.int32)

    def objects(name: str) -> np.ndarray:
        return np.asarray(table.column(name).to_pylist(), dtype=object).reshape(n)

    check_stored_paths(path, table, ["mask"])
    extra = {c: ints(c) if c in table.column_names else None for c in REFINE_COLUMNS}
    dets = Detections(
        frame=ints("frame"),
        det=ints("det"),
        label=objects("label"),
        label_index=ints("label_index"),
        score=table.column("score").to_numpy(zero_copy_only=False).astype(np.float32),
        probs=probs,
        box=box.astype(np.float32).reshape(n, 4),
        mask=objects("mask"),
        kind=objects("kind"),
        **extra,
    )
    problem = rows_problem(dets)
    if problem is not None:
        raise BadInputError(path, problem)
    return dets


def rows_problem(dets: Detections) -> str | None:
    """The first row whose values no consumer can use, as a problem naming the row and frame, or None:
    a box with NaN/inf or inverted (x1 < x0 or y1 < y0), a score or probability that is not finite in
    [0, 1], a label_index outside −1…K, a kind neither thing nor stuff."""
    box, k1 = dets.box, dets.n_entries
    checks = (
        (~np.isfinite(box).all(axis=1), lambda i: f"box has NaN or infinite values: {box[i].tolist()}"),
        (
            (box[:, 2] < box[:, 0]) | (box[:, 3] < box[:, 1]),
            lambda i: f"box is inverted (x1 < x0 or y1 < y0): {box[i].tolist()}",
        ),
        (~_in_unit(dets.score), lambda i: f"score must be in [0, 1], got {dets.score[i]:g}"),
        (~_in_unit(dets.probs).all(axis=1), lambda i: "probs must be finite and in [0, 1]"),
        (
            (dets.label_index < -1) | (dets.label_index >= k1),
            lambda i: f"label_index must be in [-1, {k1 - 1}], got {dets.label_index[i]}",
        ),
        (
            ~np.isin(dets.kind, [THING, STUFF]),
            lambda i: f"kind must be {THING!r} or {STUFF!r}, got {dets.kind[i]!r}",
        ),
    )
    for bad, problem in checks:
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return f"row {i} (frame {dets.frame[i]}): {problem(i)}"
    return None


def _in_unit(values: np.ndarray) -> np.ndarray:
    """Where values are finite and in [0, 1] (up to float32 rounding); NaN is not."""
    return (values >= 0) & (values <= 1 + _UNIT_TOL)


def read_scan_detections(path: Path, n_labels: int, frame_ids: np.ndarray, missing: str) -> Detections:
    """A scan's detections (read_detections) whose frames are all in frames.parquet; BadInputError
    naming the file otherwise (`missing`: the problem when there is no file)."""
    if not path.is_file():
        raise BadInputError(path, f"missing: {missing}")
    dets = read_detections(path, n_labels=n_labels)
    unknown = np.setdiff1d(dets.frame, frame_ids)
    if len(unknown):
        raise BadInputError(path, f"frame {unknown[0]} is not in {FRAMES.name}")
    return dets


def detections_table(dets: Detections) -> pa.Table:
    """The Arrow table of `dets`: DETECTIONS' schema, then the refine columns when present."""
    n, k1 = dets.probs.shape
    columns = [
        pa.array(dets.frame, pa.int32()),
        pa.array(dets.det, pa.int32()),
        pa.array(dets.label.tolist(), pa.string()),
        pa.array(dets.label_index, pa.int32()),
        pa.array(dets.score, pa.float32()),
        pa.ListArray.from_arrays(
            pa.array(np.arange(n + 1, dtype=np.int32) * k1), pa.array(dets.probs.ravel(), pa.float32())
        ),
        pa.FixedSizeListArray.from_arrays(pa.array(dets.box.ravel(), pa.float32()), 4),
        pa.array(dets.mask.tolist(), pa.string()),
        pa.array(dets.kind.tolist(), pa.string()),
    ]
    schema = DETECTIONS.schema
    for name in REFINE_COLUMNS:
        values = getattr(dets, name)
        if values is not None:
            columns.append(pa.array(values, pa.int32()))
            schema = schema.append(pa.field(name, pa.int32(), nullable=False))
    return pa.Table.from_arrays(columns, schema=schema)


def write_detections(path: Path, dets: Detections) -> None:
    """Write `dets` to `path` (inside a folder the caller renames into place, for atomicity)."""
    pq.write_table(detections_table(dets), path)
