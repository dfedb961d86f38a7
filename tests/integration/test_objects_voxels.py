"""`semmap objects --backend voxels` end to end on a small synthetic home (`harsh` detector, exact poses):
artifacts and their schemas, instance voxels on the true surfaces, the evaluation's voxel path, the
uncertainty lists, and disambiguation through a loopback vision-chat server.

Surfaces are checked against gt/instances.ply with a KD-tree here (independent of the stage); the full
protocol is `semmap eval objects`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import open3d as o3d
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from scipy.spatial import cKDTree

from eval.objects import evaluate
from pipelines.io.tables.objects import OBJECTS
from semmap_cli.main import cli
from tests.vlm_server import fake_vlm

UNCERTAINTY = ("semantic_uncertainty", "semantic_vacuity", "geometric_uncertainty", "instance_ambiguity")


def invoke(*args) -> dict:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return json.loads(result.output) if "--json" in args else {}


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("voxels") / "tiny"
    invoke(
        "synth",
        root,
        "--preset",
        "tiny",
        "--seed",
        3,
        "--set",
        'detector="harsh"',
        "--set",
        'poses="exact"',
        "-q",
    )
    return root


@pytest.fixture(scope="module")
def voxel_map(scan: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("vmap")
    return out / "objects", invoke("objects", scan, out, "--backend", "voxels", "--json")


def table(path: Path) -> list[dict]:
    return pq.read_table(path).to_pylist()


def test_artifacts_and_schemas(voxel_map: tuple[Path, dict]) -> None:
    out, run = voxel_map
    for name in ("objects.parquet", "voxels.parquet", "objects.ply", "uncertainty.ply", "reobserve.parquet"):
        assert (out / name).is_file(), name
    assert run["counts"]["backend"] == "voxels" and run["counts"]["objects"] >= 2
    objects = pq.read_table(out / "objects.parquet")
    assert objects.schema.names[: len(OBJECTS.schema)] == OBJECTS.schema.names
    for row in objects.to_pylist():
        for c in UNCERTAINTY:
            assert 0.0 <= row[c] <= 1.0, (c, row[c])
        assert row["voxels"] > 0 and row["observations"] >= 3  # pruned below min_observations
    voxels = pq.read_table(out / "voxels.parquet")
    assert float(voxels.schema.metadata[b"voxel_size_m"]) == 0.05
    v = voxels.to_pandas()
    assert set(v["instance"].unique()) - {-1} <= {r["instance"] for r in objects.to_pylist()}
    assert (v["occupancy"].between(0, 1)).all() and (v["hits"] >= 1).all()
    flagged = {r["instance"]: r for r in table(out / "reobserve.parquet")}
    for row in objects.to_pylist():
        assert (row["instance"] in flagged) == (row["reobserve"] or row["reclassify"])
    cloud = o3d.t.io.read_point_cloud(str(out / "objects.ply"))
    assert set(np.unique(cloud.point["instance"].numpy())) == set(v["instance"][v["instance"] >= 0])


def test_instance_voxels_lie_on_the_true_surfaces(scan: Path, voxel_map: tuple[Path, dict]) -> None:
    out, _ = voxel_map
    gt = o3d.t.io.read_point_cloud(str(scan / "gt" / "instances.ply")).point["positions"].numpy()
    v = pq.read_table(out / "voxels.parquet").to_pandas()
    keys = np.array(v["key"][v["instance"] >= 0].tolist())
    centres = (keys + 0.5) * 0.05
    dist, _ = cKDTree(gt).query(centres)
    assert np.median(dist) <= 0.05, np.median(dist)  # within one voxel of the true surface


def test_evidence_beats_hard_assignment_on_the_voxel_protocol(
    scan: Path, voxel_map: tuple[Path, dict], tmp_path: Path
) -> None:
    """The evaluation reads voxels.parquet (a sample takes its voxel's instance); per-voxel Dirichlet
    evidence keeps more of every object than the hard baseline (a voxel takes the last mask)."""
    out, _ = voxel_map
    invoke("objects", scan, tmp_path / "hard", "--backend", "voxels", "--preset", "hard")
    ours, hard = (
        evaluate(out.parent, scan).metrics["point"],
        evaluate(tmp_path / "hard", scan).metrics["point"],
    )
    assert ours["samples_assigned"] >= 2 * hard["samples_assigned"], (ours, hard)
    assert ours["samples_assigned"] > 0.2 * ours["object_samples"], ours
    assert ours["ap_25"] > hard["ap_25"], (ours, hard)


def _second_candidate(question: str) -> str:
    names = re.search(r"Which of these is it: (.*)\? Answer", question).group(1).split(", ")
    return names[1]


def test_disambiguation_answers_become_evidence(
    scan: Path, voxel_map: tuple[Path, dict], tmp_path: Path
) -> None:
    out, _ = voxel_map
    before = {r["instance"]: r for r in table(out / "objects.parquet")}
    with fake_vlm(_second_candidate) as server:
        run = invoke(
            "objects", scan, tmp_path / "vlm", "--backend", "voxels", "--disambiguate", server.url,
            "--vlm-model", "fake-vlm", "--set", "reclassify_min=0.0", "--set", "vlm_max_instances=2",
            "--json",
        )  # fmt: skip
    assert run["counts"]["vlm_instances"] == 2 and run["counts"]["vlm_answers"] == 2 * 3
    assert len(server.requests) == 6
    after = {r["instance"]: r for r in table(tmp_path / "vlm" / "objects" / "objects.parquet")}
    assert after.keys() == before.keys()
    moved = [i for i in before if after[i]["probs"] != before[i]["probs"]]
    assert len(moved) == 2
    for i in moved:  # the answered class (each instance's second candidate) gained probability
        second = np.argsort(-np.array(before[i]["probs"]))[1]
        assert after[i]["probs"][second] > before[i]["probs"][second] + 0.05
