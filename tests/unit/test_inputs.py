"""Where a stage's detections come from (pipelines/io/inputs.py) and how its manifest records them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipelines.errors import BadInputError
from pipelines.io.artifacts import MANIFEST, StageOutput
from pipelines.io.inputs import DetectionsSource, in_scan


def test_a_source_is_the_scans_own_or_located_from_out_or_its_detections_folder(tmp_path: Path) -> None:
    scan, out = tmp_path / "scan", tmp_path / "out"
    (out / "detections").mkdir(parents=True)
    (out / "detections" / "detections.parquet").write_bytes(b"")
    own = DetectionsSource.resolve(None, scan)
    assert own.table == scan / "detections.parquet" and own.root == scan and own.artifact() is None
    for given in (out, out / "detections"):
        src = DetectionsSource.resolve(given, scan)
        assert src.root == out / "detections" and src.artifact() == src.table
        assert src.mask_path("masks/000001_000.png") == out / "detections" / "masks" / "000001_000.png"
    with pytest.raises(BadInputError) as err:
        DetectionsSource.locate(scan)
    assert str(err.value).startswith(f"{scan}: no detections.parquet")
    assert in_scan("scan") and in_scan("scan.detections") and not in_scan("detections")


def test_the_manifest_records_the_artifacts_read(tmp_path: Path) -> None:
    table = tmp_path / "out" / "detections" / "detections.parquet"
    with StageOutput(
        tmp_path / "out", "objects", {}, inputs=[], artifacts={"detections": table, "floorplan": None}
    ):
        pass
    m = json.loads((tmp_path / "out" / "objects" / MANIFEST).read_text())
    assert m["artifacts"] == {"detections": str(table.absolute()), "floorplan": None}
    with StageOutput(tmp_path / "out", "other", {}, inputs=[]):
        pass
    assert "artifacts" not in json.loads((tmp_path / "out" / "other" / MANIFEST).read_text())
