"""Reading a Parquet table a stage needs, with the error contract: a one-line BadInputError naming the
file when it is missing, unreadable, or lacks a column."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.errors import BadInputError


def read_table(
    path: Path,
    columns: Sequence[str] = (),
    *,
    missing: str = "missing",
    unreadable: str = "unreadable Parquet",
) -> pa.Table:
    """The table at `path` with at least `columns`; BadInputError(path, `missing`) when it is not a
    file, "`unreadable` (the reader's first line)" when it cannot be read, "missing columns: …"."""
    path = Path(path)
    if not path.is_file():
        raise BadInputError(path, missing)
    try:
        # ParquetFile, not pq.read_table: that one goes through pyarrow.dataset, whose import (with
        # pandas) costs 0.4 s, most of `semmap validate`'s start-up
        with pq.ParquetFile(path) as f:
            table = f.read()
    except (OSError, pa.ArrowException) as exc:
        raise BadInputError(path, f"{unreadable} ({str(exc).splitlines()[0]})") from None
    absent = [c for c in columns if c not in table.column_names]
    if absent:
        raise BadInputError(path, f"missing columns: {', '.join(absent)}")
    return table
