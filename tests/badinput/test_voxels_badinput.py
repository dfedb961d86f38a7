"""`semmap objects --backend voxels` and `semmap eval objects` on a voxel map with one thing wrong:
exit 2, one line naming the option or file, nothing written."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from eval.objects import load_voxels
from pipelines.errors import BadInputError
from tests.badinput.helpers import assert_one_line_error, run_cli, snapshot
from tests.badinput.test_objects_badinput import FRAMES, _with_detections
from tests.factories import make_scan
from tests.vlm_server import fake_vlm


@pytest.fixture
def scan(tmp_path: Path) -> Path:
    return _with_detections(make_scan(tmp_path / "scan", FRAMES))


@pytest.mark.parametrize(
    ("args", "where", "problem"),
    [
        (("--disambiguate", "localhost:11434", "--vlm-model", "m"), "--disambiguate", "not an http(s) URL"),
        (("--disambiguate", "http://", "--vlm-model", "m"), "--disambiguate", "not an http(s) URL"),
        (
            ("--disambiguate", "http://127.0.0.1:9/v1", "--vlm-model", "m"),
            "--disambiguate",
            "no usable answer",
        ),
        (("--disambiguate", "http://127.0.0.1:9/v1"), "--vlm-model", "a model name is needed"),
        (("--set", "voxel_size_m=0.5"), "--set", "voxel_size_m must be in [0.02, 0.1] (got 0.5)"),
        (("--set", 'instance_evidence="soft"'), "--set", "instance_evidence"),
    ],
)
def test_voxels_rejects_bad_options(
    scan: Path, tmp_path: Path, args: tuple, where: str, problem: str
) -> None:
    out = tmp_path / "out"
    before = snapshot(scan)
    assert_one_line_error(run_cli("objects", scan, out, "--backend", "voxels", *args), where, problem)
    assert not out.exists(), "nothing may be written, not even the parent folder"
    assert snapshot(scan) == before


def test_disambiguate_needs_the_voxels_backend(scan: Path, tmp_path: Path) -> None:
    with fake_vlm("chair") as server:
        result = run_cli("objects", scan, tmp_path / "out", "--disambiguate", server.url, "--vlm-model", "m")
    assert_one_line_error(result, "--disambiguate", "only the voxels backend disambiguates")
    assert not (tmp_path / "out").exists()


def test_voxels_does_not_update_an_earlier_map(scan: Path, tmp_path: Path) -> None:
    first = tmp_path / "first"
    assert run_cli("objects", scan, first).exit_code == 0
    result = run_cli("objects", scan, tmp_path / "out", "--backend", "voxels", "--map", first)
    assert_one_line_error(result, "--map", "no --map update yet")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("metadata", "problem"),
    [({}, "voxel_size_m missing or not a number"), ({b"voxel_size_m": b"-1"}, "must be positive")],
)
def test_eval_rejects_voxels_without_a_valid_size(
    scan: Path, tmp_path: Path, metadata: dict, problem: str
) -> None:
    out = tmp_path / "out"
    assert run_cli("objects", scan, out, "--backend", "voxels").exit_code == 0
    path = out / "objects" / "voxels.parquet"
    pq.write_table(pq.read_table(path).replace_schema_metadata(metadata), path)
    with pytest.raises(BadInputError) as err:  # the scan has no gt/: eval's voxel reader alone
        load_voxels(path)
    assert err.value.path == str(path) and problem in err.value.problem
