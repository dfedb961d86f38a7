"""objects.parquet (pipelines/objects/model.py): round trip through the shared schema, and bad tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh

from pipelines.errors import BadInputError
from pipelines.io.tables.objects import ASSOCIATIONS, GLB, OBJECTS, PLY, PNG, REMOVED
from pipelines.objects.artifacts import write_artifacts
from pipelines.objects.model import MapObject, objects_table, read_objects, write_objects

LABELS = ["chair", "cup"]


def objects() -> list[MapObject]:
    chair = np.array([1, 1, 0, 0, 1, 1, 0, 0], bool)
    return [
        MapObject(3, np.array([0.1, 0.7, 0.2]), 0.9, np.array([1.0, 2.0, 0.4]), np.array([0.5, 0.4, 0.8]),
                  0.3, chair, 12, 14, 5, 40, 1),
        MapObject(7, np.array([0.2, 0.1, 0.7]), 0.2, np.zeros(3), np.array([0.1, 0.1, 0.2]), -0.1,
                  np.zeros(8, bool), 3, 9, 50, 60, 2, REMOVED),
    ]  # fmt: skip


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "objects.parquet"
    write_objects(path, objects(), LABELS)
    table = pq.read_table(path)
    assert table.schema.equals(OBJECTS.schema)
    assert table.column("label").to_pylist() == ["cup", "other"]
    assert table.column("label_index").to_pylist() == [1, 2]
    assert np.allclose(table.column("entropy").to_numpy(), [0.8018, 0.8018], atol=1e-4)
    back = read_objects(path, n_entries=3)
    for a, b in zip(objects(), back, strict=True):
        assert a.instance == b.instance and a.status == b.status and a.views == b.views
        assert np.allclose(a.probs, b.probs, atol=1e-6) and np.allclose(a.centre, b.centre)
        assert np.array_equal(a.corners_observed, b.corners_observed)


def test_an_empty_map_is_a_valid_table(tmp_path: Path) -> None:
    write_objects(tmp_path / "o.parquet", [], LABELS)
    assert read_objects(tmp_path / "o.parquet", 3) == []


def test_an_empty_map_writes_every_file(tmp_path: Path) -> None:
    write_artifacts(tmp_path, [], LABELS, [], 1, None)
    assert {p.name for p in tmp_path.iterdir()} == {f.name for f in (OBJECTS, ASSOCIATIONS, PLY, GLB, PNG)}
    scene = trimesh.load(GLB.path(tmp_path))
    assert isinstance(scene, trimesh.Scene) and not scene.geometry


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda t: t.drop_columns(["views"]), "missing columns: views"),
        (lambda t: t, "another label set"),
        (lambda t: t.set_column(15, "status", pa.array(["active", "gone"])), "status must be"),
    ],
)
def test_bad_tables_name_the_file(tmp_path: Path, edit, problem: str) -> None:
    path = tmp_path / "objects.parquet"
    pq.write_table(edit(objects_table(objects(), LABELS)), path)
    n = 4 if problem == "another label set" else 3
    with pytest.raises(BadInputError, match=problem) as err:
        read_objects(path, n)
    assert str(path) in str(err.value)
