"""`semmap eval objects` on broken inputs: exit 2, one line naming the file, no report written."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import open3d as o3d
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipelines.io.tables.objects import OBJECTS
from tests.badinput.helpers import assert_one_line_error, garbage, remove, run_cli, snapshot
from tests.factories import make_scan

GT_OBJECTS, PLY, VIS, CHANGES = (
    "gt/objects.parquet",
    "gt/instances.ply",
    "gt/visibility.json",
    "gt/changes.json",
)
BOX = {"centre": [0.0, 2.0, 0.5], "size": [0.5, 0.5, 1.0], "yaw": 0.0}


def _truth(
    scan: Path, columns: tuple[str, ...] = ("instance", "label", "in_label_set", "centre", "size", "yaw")
):
    """gt/ of the factory scan (labels chair, table): a chair seen well, samples on it and the floor."""
    (scan / "gt").mkdir(exist_ok=True)
    rows = {"instance": [1], "label": ["chair"], "in_label_set": [True], **{k: [v] for k, v in BOX.items()}}
    pq.write_table(pa.table({c: rows[c] for c in columns}), scan / GT_OBJECTS)
    pts = np.array([[0.0, 2.0, 0.5], [0.1, 2.1, 0.9], [3.0, 3.0, 0.0]], np.float32)
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(pts))
    cloud.point["instance"] = o3d.core.Tensor(np.array([[1], [1], [0]], np.int32))
    o3d.t.io.write_point_cloud(str(scan / PLY), cloud)
    (scan / VIS).write_text(json.dumps({"objects": {"1": 50000}}))
    return scan / GT_OBJECTS


def _map(out: Path, **changes: list) -> Path:
    """OUT/objects/objects.parquet: the chair, mapped right; `changes` replace whole columns."""
    row = {f.name: 1 for f in OBJECTS.schema if pa.types.is_integer(f.type)}
    row |= {"label": "chair", "label_index": 0, "probs": [0.9, 0.05, 0.05], "entropy": 0.4, "score": 0.9}
    row |= {**BOX, "corners_observed": [True] * 8, "status": "active"}
    table = pa.Table.from_pylist([row], schema=OBJECTS.schema)
    for name, values in changes.items():
        table = (
            table.drop_columns([name])
            if values is None
            else table.set_column(table.schema.get_field_index(name), name, pa.array(values))
        )
    (out / "objects").mkdir(parents=True, exist_ok=True)
    pq.write_table(table, out / "objects" / OBJECTS.name)
    return out / "objects" / OBJECTS.name


def _valid(root: Path) -> tuple[Path, Path]:
    scan = make_scan(root / "scan", frames=4)
    _truth(scan)
    _map(root / "out")
    return root / "out", scan


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# Each case breaks the valid setup (root, OUT, GT) and returns (args after `eval objects`, file, problem).
Breaker = Callable[[Path, Path, Path], tuple[list, Path, str]]
CASES: dict[str, Breaker] = {
    "pred_without_objects_table": lambda r, o, s: (
        [r / "scan", s],
        r / "scan",
        "no objects.parquet here or in objects/",
    ),
    "objects_garbage": lambda r, o, s: ([o, s], garbage(o / "objects" / OBJECTS.name), "unreadable"),
    "objects_without_status": lambda r, o, s: ([o, s], _map(o, status=None), "missing columns: status"),
    "objects_bad_status": lambda r, o, s: ([o, s], _map(o, status=["gone"]), "status must be active or"),
    "objects_unknown_label": lambda r, o, s: ([o, s], _map(o, label=["sofa"]), "label 'sofa' is neither"),
    "objects_nan_centre": lambda r, o, s: (
        [o, s],
        _map(o, centre=pa.array([[np.nan, 0.0, 0.0]], pa.list_(pa.float64(), 3))),
        "column centre has NaN",
    ),
    "objects_short_size": lambda r, o, s: (
        [o, s],
        _map(o, size=pa.array([[1.0, 1.0]], pa.list_(pa.float64()))),
        "column size must hold numbers (3 per row)",
    ),
    "objects_score_as_text": lambda r, o, s: (
        [o, s],
        _map(o, score=pa.array(["high"])),
        "column score must hold numbers, without nulls",
    ),
    "objects_negative_size": lambda r, o, s: (
        [o, s],
        _map(o, size=pa.array([[1.0, -1.0, 1.0]], pa.list_(pa.float64(), 3))),
        "box sizes must not be negative",
    ),
    "objects_duplicate_instances": lambda r, o, s: (
        [o, s],
        _duplicate_rows(o),
        "duplicate instance ids",
    ),
    "gt_not_a_scan": lambda r, o, s: ([o, r / "nowhere"], r / "nowhere", "not a directory"),
    "gt_objects_missing": lambda r, o, s: ([o, s], remove(s / GT_OBJECTS), "missing (GT needs it)"),
    "gt_objects_without_in_label_set": lambda r, o, s: (
        [o, s],
        _truth(s, ("instance", "label", "centre", "size", "yaw")),
        "missing columns: in_label_set",
    ),
    "gt_visibility_garbage": lambda r, o, s: ([o, s], _write(s / VIS, "[1, 2"), "not a visibility file"),
    "gt_visibility_without_objects": lambda r, o, s: (
        [o, s],
        _write(s / VIS, '{"walls": {}}'),
        "not a visibility file",
    ),
    "gt_instances_garbage": lambda r, o, s: ([o, s], garbage(s / PLY), "unreadable, or its vertices"),
    "gt_changes_garbage": lambda r, o, s: (
        [o, s],
        _write(s / CHANGES, '[{"instance": 1, "change": "moved", "old_centre": [1, 2]}]'),
        "not a list of object changes",
    ),
    "unknown_config_key": lambda r, o, s: ([o, s, "--set", "iou=0.3"], Path("--set"), "unknown key 'iou'"),
    "bad_config_choice": lambda r, o, s: (
        [o, s, "--set", 'point_tie="largest"'],
        Path("--set"),
        "point_tie must be one of",
    ),
}


def _duplicate_rows(out: Path) -> Path:
    path = out / "objects" / OBJECTS.name
    table = pq.read_table(path)
    pq.write_table(pa.concat_tables([table, table]), path)
    return path


@pytest.mark.parametrize("name", list(CASES))
def test_eval_objects_reports_bad_input(name: str, tmp_path: Path) -> None:
    out, scan = _valid(tmp_path)
    args, bad_file, problem = CASES[name](tmp_path, out, scan)
    before = snapshot(tmp_path)
    result = run_cli("eval", "objects", *args)
    assert_one_line_error(result, bad_file, problem)
    assert snapshot(tmp_path) == before


def test_the_valid_setup_passes(tmp_path: Path) -> None:
    """The cases above break one thing each of a setup that works (and scores the one chair right)."""
    out, scan = _valid(tmp_path)
    result = run_cli("eval", "objects", out, scan, "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["box"]["ap_50"] == 1.0 and report["point"]["ap_50"] == 1.0
    assert (out / "eval" / "objects" / "report.json").is_file()
