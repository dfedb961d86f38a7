"""One home for every file contract: a table's (or document's) name, schema, reader and writer.

Each family module (scan, floorplan, objects, places, localize, gt, reports) declares its files once;
stages, synth and eval read and write through these objects instead of spelling names or schemas
again. docs/artifacts.md and docs/ground-truth.md describe the columns declared here.

    from pipelines.io.tables import floorplan
    walls = floorplan.WALLS.read(out / "floorplan", columns=["start", "end"])
    floorplan.WALLS.write(rows, stage_dir)
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.errors import BadInputError
from pipelines.io.parquet import read_table

# column name → (accepts the Arrow type, what it must be), checked when the column is present
ColumnTypes = dict[str, tuple[Callable[[pa.DataType], bool], str]]
Rows = pa.Table | Mapping[str, Any] | Sequence[Mapping[str, Any]]


def column_type_problem(schema: pa.Schema, types: ColumnTypes) -> str | None:
    """The first column of `schema` whose type is wrong, as a problem message, or None."""
    for name, (ok, kind) in types.items():
        if name in schema.names and not ok(schema.field(name).type):
            return f"column {name} must be {kind}, got {schema.field(name).type}"
    return None


@dataclass(frozen=True)
class FileName:
    """A file other than a table or JSON document (geometry, pictures), relative to its folder."""

    name: str

    def path(self, folder: Path) -> Path:
        return Path(folder) / self.name


@dataclass(frozen=True, kw_only=True)
class JsonDoc(FileName):
    """A JSON document; written indented with a final newline, read with the BadInputError contract."""

    indent: int = 1

    def read(self, where: Path, *, missing: str = "missing") -> Any:
        """The parsed document in folder `where` (or at the path `where`); BadInputError naming the file
        when it is missing or not JSON."""
        path = _resolve(self, where)
        if not path.is_file():
            raise BadInputError(path, missing)
        try:
            return json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInputError(path, f"unreadable JSON ({exc})") from None

    def write(self, doc: Any, folder: Path) -> Path:
        path = _new_file(self, folder)
        path.write_text(json.dumps(doc, indent=self.indent) + "\n")
        return path


@dataclass(frozen=True, kw_only=True)
class Table(FileName):
    """A Parquet table: `schema` is what the writer produces; a reader needs the `required` columns
    (all of the schema's by default) with the types of `column_types`. Writers may append columns
    after the schema's (e.g. the voxels backend's uncertainty columns of objects.parquet)."""

    schema: pa.Schema
    required: tuple[str, ...] | None = None
    column_types: ColumnTypes | None = None

    @property
    def required_columns(self) -> tuple[str, ...]:
        return tuple(self.schema.names) if self.required is None else self.required

    def read(
        self,
        where: Path,
        columns: Sequence[str] | None = None,
        *,
        missing: str = "missing",
        unreadable: str = "unreadable Parquet",
    ) -> pa.Table:
        """The table in folder `where` (or at the path `where`) with at least `columns` (default: the
        required ones), type-checked; a one-line BadInputError naming the file otherwise."""
        path = _resolve(self, where)
        needed = self.required_columns if columns is None else columns
        table = read_table(path, needed, missing=missing, unreadable=unreadable)
        problem = column_type_problem(table.schema, self.column_types or {})
        if problem is not None:
            raise BadInputError(path, problem)
        return table

    def table(self, data: Rows) -> pa.Table:
        """`data` as an Arrow table: rows (list of dicts) or columns (dict) are cast to the schema;
        an Arrow table is taken as it is (its writer built it with the schema's types)."""
        if isinstance(data, pa.Table):
            return data
        if isinstance(data, Mapping):
            return pa.Table.from_pydict(dict(data), schema=self.schema)
        return pa.Table.from_pylist(list(data), schema=self.schema)

    def write(self, data: Rows, folder: Path, metadata: Mapping[bytes, bytes] | None = None) -> Path:
        """Write `data` (see `table`) into `folder` (a stage's temporary folder, renamed into place by
        its owner); `metadata` replaces the schema metadata. Returns the path written."""
        table = self.table(data)
        absent = [c for c in self.required_columns if c not in table.column_names]
        if absent:
            raise ValueError(f"{self.name}: writer is missing columns {absent}")
        if metadata is not None:
            table = table.replace_schema_metadata(dict(metadata))
        path = _new_file(self, folder)
        pq.write_table(table, path)
        return path


def _resolve(file: FileName, where: Path) -> Path:
    """`where` itself when it names a file of the same type (suffix), else the file inside folder `where`."""
    where = Path(where)
    return where if where.suffix == Path(file.name).suffix and not where.is_dir() else file.path(where)


def _new_file(file: FileName, folder: Path) -> Path:
    """The path of `file` in `folder`, its parent created (names such as gt/objects.parquet)."""
    path = file.path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
