"""`semmap refine-poses` on a synthetic home with amcl-like poses: the poses get closer to the truth,
the output is a valid scan that differs from the input only in its poses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.io.artifacts import MANIFEST
from semmap_cli.main import cli


def invoke(*args: str | Path) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.output


def poses(path: Path) -> np.ndarray:
    return np.array(pq.read_table(path).column("T_world_cam").to_pylist()).reshape(-1, 4, 4)


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """home3, seed 3, amcl-like poses, 120 frames at 160×120."""
    scan = tmp_path_factory.mktemp("poses") / "home3"
    args = ("--preset", "home3", "--seed", 3, "--frames", 120, "--width", 160, "--height", 120)
    code, out = invoke("synth", scan, *args, "--poses", "amcl-like", "-q")
    assert code == 0, out
    return scan


@pytest.fixture(scope="module")
def refined(home: Path) -> tuple[Path, dict]:
    dst = home.parent / "refined"
    code, out = invoke("refine-poses", home, dst, "-q", "--json")
    assert code == 0, out
    return dst, json.loads(out)


def test_refined_poses_are_closer_to_the_truth(home: Path, refined: tuple[Path, dict]) -> None:
    dst, counts = refined
    assert counts["registrations"] >= counts["refined_frames"]  # the frames are tied together
    truth = poses(home / "gt" / "trajectory.parquet")
    before = np.median(np.linalg.norm(poses(home / "frames.parquet")[:, :3, 3] - truth[:, :3, 3], axis=1))
    after = np.median(np.linalg.norm(poses(dst / "frames.parquet")[:, :3, 3] - truth[:, :3, 3], axis=1))
    assert after <= 0.8 * before, (before, after)
    code, out = invoke("validate", dst)
    assert code == 0, out


def test_only_the_poses_change(home: Path, refined: tuple[Path, dict]) -> None:
    dst = refined[0]
    a, b = pq.read_table(home / "frames.parquet"), pq.read_table(dst / "frames.parquet")
    assert a.schema == b.schema
    for name in ("frame", "timestamp", "rgb", "depth"):
        assert a.column(name) == b.column(name)
    covs = np.array(b.column("pose_cov").to_pylist()).reshape(-1, 6, 6)
    assert np.all(np.linalg.eigvalsh(covs) > 0)
    assert sorted(p.name for p in dst.iterdir()) == sorted([*(p.name for p in home.iterdir()), MANIFEST])
    assert all((dst / p.name).is_symlink() for p in home.iterdir() if p.name != "frames.parquet")


def test_an_up_to_date_destination_is_skipped(home: Path, refined: tuple[Path, dict]) -> None:
    """DST's manifest records the run: the same scan and configuration skip it, --force or another
    configuration redo it."""
    dst = refined[0]
    frames = dst / "frames.parquet"

    def again(*args: str) -> tuple[dict, int]:
        code, out = invoke("refine-poses", home, dst, "-q", "--json", *args)
        assert code == 0, out
        return json.loads(out), frames.stat().st_mtime_ns

    written = frames.stat().st_mtime_ns
    result, mtime = again()
    assert result["skipped"] and mtime == written
    assert result["registrations"] == refined[1]["registrations"]  # the counts of the run that wrote DST
    result, mtime = again("--force")
    assert not result["skipped"] and mtime != written
    result, changed = again("--set", "loop_max=4")
    assert not result["skipped"] and changed != mtime
    assert json.loads((dst / MANIFEST).read_text())["config"]["loop_max"] == 4
