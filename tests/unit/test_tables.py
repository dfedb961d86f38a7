"""pipelines/io/tables: every declared file round-trips through its writer and reader, and readers keep
the error contract (a one-line BadInputError naming the file)."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import pipelines.io.tables as tables
from pipelines.errors import BadInputError
from pipelines.io import masks
from pipelines.io.tables import FileName, JsonDoc, Table, floorplan, objects
from pipelines.io.tables.scan import FRAMES
from tests.conftest import ROOT

FAMILIES = [
    importlib.import_module(f"{tables.__name__}.{m.name}") for m in pkgutil.iter_modules(tables.__path__)
]
DECLARED = [(f"{mod.__name__.rsplit('.', 1)[1]}.{k}", v) for mod in FAMILIES for k, v in vars(mod).items()]
TABLES = [(name, t) for name, t in DECLARED if isinstance(t, Table)]


def test_every_file_is_declared_once() -> None:
    """Within a folder, no two declarations name the same file (names relative to their folder)."""
    files = [(name.split(".")[0], f.name) for name, f in DECLARED if isinstance(f, FileName)]
    repeated = {f for f in files if files.count(f) > 1}
    assert not repeated


def _sample(field: pa.Field) -> object:
    """One value of the field's type."""
    t = field.type
    if pa.types.is_fixed_size_list(t):
        return [_sample(pa.field("v", t.value_type))] * t.list_size
    if pa.types.is_list(t):
        return [_sample(pa.field("v", t.value_type))]
    if pa.types.is_string(t):
        return "x"
    if pa.types.is_boolean(t):
        return True
    return 1


@pytest.mark.parametrize(("name", "table"), TABLES, ids=[n for n, _ in TABLES])
def test_table_round_trip(tmp_path: Path, name: str, table: Table) -> None:
    """Rows are cast to the schema on writing and read back equal, from the folder or the file's path."""
    rows = [{f.name: _sample(f) for f in table.schema}] * 2
    path = table.write(rows, tmp_path)
    assert path == table.path(tmp_path) and path.is_file()
    for where in (tmp_path, path):
        back = table.read(where)
        assert back.schema.equals(table.schema) and back.to_pylist() == table.table(rows).to_pylist()


def test_read_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(BadInputError, match=r"walls\.parquet: missing"):
        floorplan.WALLS.read(tmp_path)
    floorplan.WALLS.path(tmp_path).write_bytes(b"not parquet")
    with pytest.raises(BadInputError, match=r"walls\.parquet: unreadable Parquet"):
        floorplan.WALLS.read(tmp_path)
    pq.write_table(pa.table({"instance": pa.array([1], pa.int32())}), objects.OBJECTS.path(tmp_path))
    with pytest.raises(BadInputError, match=r"objects\.parquet: missing columns: label"):
        objects.OBJECTS.read(tmp_path)


def test_column_types_are_checked(tmp_path: Path) -> None:
    FRAMES.write(pa.table({c: ["a"] if c == "frame" else [None] for c in FRAMES.schema.names}), tmp_path)
    with pytest.raises(BadInputError, match=r"frames\.parquet: column frame must be integer"):
        FRAMES.read(tmp_path)


def test_metadata_is_written(tmp_path: Path) -> None:
    rows = {f.name: [_sample(f)] for f in objects.VOXELS.schema}
    objects.VOXELS.write(rows, tmp_path, metadata={objects.VOXEL_SIZE_KEY: b"0.05"})
    assert objects.VOXELS.read(tmp_path).schema.metadata == {objects.VOXEL_SIZE_KEY: b"0.05"}


def test_json_doc(tmp_path: Path) -> None:
    doc = JsonDoc("gt/places.json")
    assert doc.write({"places": []}, tmp_path).read_text() == '{\n "places": []\n}\n'
    assert doc.read(tmp_path) == {"places": []}
    doc.path(tmp_path).write_text("{")
    with pytest.raises(BadInputError, match=r"places\.json: unreadable JSON"):
        doc.read(tmp_path)


def test_wall_segments_cut_doors(tmp_path: Path) -> None:
    wall = {f.name: _sample(f) for f in floorplan.WALLS.schema}
    floorplan.WALLS.write([{**wall, "wall": 3, "start": [0, 0], "end": [4, 0]}], tmp_path)
    door = {"wall": 3, "kind": floorplan.DOOR, "start": [2.5, 0.0], "end": [1.5, 0.0]}
    window = {**door, "kind": "window", "start": [0.0, 0.0], "end": [1.0, 0.0]}
    base = {f.name: _sample(f) for f in floorplan.OPENINGS.schema}
    floorplan.OPENINGS.write([{**base, **o} for o in (door, window)], tmp_path)
    [(a, b, gaps)] = floorplan.wall_segments(tmp_path)
    assert a.tolist() == [0, 0] and b.tolist() == [4, 0] and gaps == [(1.5, 2.5)]


def test_mask_png_round_trip(tmp_path: Path) -> None:
    mask = np.zeros((6, 8), np.uint8)
    mask[2:4, 1:5] = 255
    path = tmp_path / masks.mask_name(7, 2)
    assert masks.mask_name(7, 2) == "masks/000007_002.png"
    path.parent.mkdir()
    path.write_bytes(masks.encode_mask(mask))
    assert (masks.read_mask(path, 8, 6) > 0).tolist() == (mask > 0).tolist()
    masks.write_mask(tmp_path / "b.png", mask)
    assert (tmp_path / "b.png").read_bytes() == path.read_bytes()


DOCS = {  # family → the pages documenting its tables
    "floorplan": ("artifacts.md",),
    "objects": ("artifacts.md",),
    "places": ("artifacts.md",),
    "localize": ("artifacts.md",),
    "reports": ("artifacts.md",),
    "scan": ("scan-format.md", "detections-format.md"),
    "gt": ("ground-truth.md", "detections-format.md"),
}


@pytest.mark.parametrize(("name", "table"), TABLES, ids=[n for n, _ in TABLES])
def test_table_is_documented(name: str, table: Table) -> None:
    """Every declared table's file name and columns appear in backticks on its family's pages."""
    family = name.split(".")[0]
    text = "".join((ROOT / "docs" / page).read_text() for page in DOCS[family])
    text = re.sub(r"```.*?```", "", text, flags=re.S)  # code blocks would shift the backtick pairs
    words = {w for quoted in re.findall(r"`([^`]+)`", text) for w in re.split(r"[^\w{}<>]+", quoted)}
    assert Path(table.name).name in text
    assert [c for c in table.schema.names if c not in words] == []
