"""The instance map both backends build: one `MapObject` per physical object, and `objects.parquet`.

A map object is what the table OBJECTS (pipelines/io/tables/objects.py) stores: a fused class
distribution over the scan's K labels plus `other`, an existence score, a gravity-aligned box
(pipelines/core/boxes3d.py convention), which of its corners were ever observed, how often it was
detected and expected, and whether it is still in the map (`active`) or was forgotten (`removed`). A
backend keeps its own evidence (weights, counts) next to these fields and fills them in before writing.

    objects = read_objects(OBJECTS.path(OUT1 / "objects"), n_entries=K + 1)
    write_objects(OBJECTS.path(st.dir), objects, labels)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.core.categorical import entropy, normalize
from pipelines.errors import BadInputError
from pipelines.io.tables.objects import ACTIVE, OBJECTS, REMOVED

OTHER = "other"


@dataclass
class MapObject:
    """One mapped object (a row of objects.parquet)."""

    instance: int
    probs: np.ndarray  # (K+1,) fused class distribution, `other` last
    score: float  # existence probability
    centre: np.ndarray  # (3,) world, m
    size: np.ndarray  # (3,) full extents along the box's x, y and world z, m
    yaw: float  # rad about world z
    corners_observed: np.ndarray = field(default_factory=lambda: np.zeros(8, bool))
    observations: int = 0  # detections fused
    views: int = 0  # frames it was detected in or should have been
    first_seen: int = 0  # frame
    last_seen: int = 0  # frame
    session: int = 1  # last session that saw or updated it
    status: str = ACTIVE

    @property
    def label_index(self) -> int:
        return int(np.argmax(self.probs))

    @property
    def active(self) -> bool:
        return self.status == ACTIVE

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(centre, size, yaw), the form pipelines.core.boxes3d takes."""
        return self.centre, self.size, self.yaw


def entry_names(labels: list[str]) -> list[str]:
    """The K+1 names of a distribution's entries: the scan's labels, then `other`."""
    return [*labels, OTHER]


def objects_table(objects: list[MapObject], labels: list[str]) -> pa.Table:
    """The Arrow table (OBJECTS' schema) of `objects`, in the given order."""
    names = entry_names(labels)
    n, k1 = len(objects), len(names)
    probs = normalize(np.array([o.probs for o in objects], np.float64).reshape(n, k1))
    idx = probs.argmax(axis=1) if n else np.zeros(0, int)

    def fixed(values: list, width: int, kind: pa.DataType) -> pa.FixedSizeListArray:
        flat = np.asarray(values, dtype=kind.to_pandas_dtype()).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, kind), width)

    def ints(name: str) -> pa.Array:
        return pa.array([int(getattr(o, name)) for o in objects], pa.int32())

    columns = {
        "instance": ints("instance"),
        "label": pa.array([names[i] for i in idx], pa.string()),
        "label_index": pa.array(idx.astype(np.int32), pa.int32()),
        "probs": pa.ListArray.from_arrays(
            pa.array(np.arange(n + 1, dtype=np.int32) * k1), pa.array(probs.ravel(), pa.float32())
        ),
        "entropy": pa.array(entropy(probs).astype(np.float32) if n else [], pa.float32()),
        "score": pa.array([float(o.score) for o in objects], pa.float32()),
        "centre": fixed([o.centre for o in objects], 3, pa.float64()),
        "size": fixed([o.size for o in objects], 3, pa.float64()),
        "yaw": pa.array([float(o.yaw) for o in objects], pa.float64()),
        "corners_observed": fixed([o.corners_observed for o in objects], 8, pa.bool_()),
        "observations": ints("observations"),
        "views": ints("views"),
        "first_seen": ints("first_seen"),
        "last_seen": ints("last_seen"),
        "session": ints("session"),
        "status": pa.array([o.status for o in objects], pa.string()),
    }
    return pa.Table.from_arrays([columns[f.name] for f in OBJECTS.schema], schema=OBJECTS.schema)


def write_objects(path: Path, objects: list[MapObject], labels: list[str]) -> None:
    """Write objects.parquet (inside a folder the caller renames into place, for atomicity)."""
    pq.write_table(objects_table(objects, labels), path)


def read_objects(path: Path, n_entries: int) -> list[MapObject]:
    """Load an objects.parquet; BadInputError names the file when it is unreadable, malformed or made
    with another label set (`n_entries` = K + 1)."""
    table = OBJECTS.read(
        path,
        missing="missing (expected the objects.parquet of an earlier `semmap objects`)",
        unreadable="unreadable objects table",
    )
    rows = table.select(OBJECTS.schema.names).to_pylist()
    out = []
    for i, r in enumerate(rows):
        if any(v is None for v in r.values()):
            raise BadInputError(path, f"row {i} has null values")
        probs = np.asarray(r["probs"], np.float64)
        if len(probs) != n_entries:
            raise BadInputError(
                path,
                f"probs have {len(probs)} entries, the scan's labels need {n_entries} (another label set)",
            )
        geometry = np.array([*r["centre"], *r["size"], r["yaw"], *probs, r["score"]], np.float64)
        if not np.all(np.isfinite(geometry)) or min(r["size"]) <= 0:
            raise BadInputError(path, f"row {i}: box, probs and score must be finite with positive sizes")
        if r["status"] not in (ACTIVE, REMOVED):
            raise BadInputError(
                path, f"row {i}: status must be {ACTIVE!r} or {REMOVED!r}, got {r['status']!r}"
            )
        out.append(
            MapObject(
                instance=int(r["instance"]),
                probs=normalize(probs),
                score=float(r["score"]),
                centre=np.asarray(r["centre"], np.float64),
                size=np.asarray(r["size"], np.float64),
                yaw=float(r["yaw"]),
                corners_observed=np.asarray(r["corners_observed"], bool),
                observations=int(r["observations"]),
                views=int(r["views"]),
                first_seen=int(r["first_seen"]),
                last_seen=int(r["last_seen"]),
                session=int(r["session"]),
                status=r["status"],
            )
        )
    if len({o.instance for o in out}) != len(out):
        raise BadInputError(path, "duplicate instance ids")
    return out
