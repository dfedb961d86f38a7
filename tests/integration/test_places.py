"""`semmap places`, `places plan-views`, `places simulate` and `eval places` end to end on a small
synthetic home."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.places import policy_metrics
from pipelines.io.config import resolve_config
from pipelines.io.labels import COCO_LABELS
from pipelines.io.scan_reader import Scan
from pipelines.io.tables.objects import OBJECTS
from pipelines.io.tables.places import read_traces
from pipelines.places import SIM_CONFIG
from pipelines.places.simulate import load_world, simulate
from pipelines.places.simulate_stage import Inputs
from pipelines.places.simulate_stage import run as run_simulation
from semmap_cli.main import cli

POLICIES = ("mdp", "fixed", "rotating", "explore")


def semmap(*args: object) -> str:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result.output


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scan = tmp_path_factory.mktemp("places") / "home"
    sets = ["seed=0", "width=160", "height=120", 'detector="none"', "fps=2", "gt_points_per_m2=5"]
    semmap("synth", scan, "--preset", "home3", *[a for s in sets for a in ("--set", s)], "-q")
    return scan


def truth_map(scan: Path, root: Path) -> Path:
    """A MAP whose objects are the scan's true objects (in-set labels certain, others `other`)."""
    objects = pq.read_table(scan / "gt" / "objects.parquet").to_pylist()
    K = len(COCO_LABELS)
    rows = []
    for o in objects:
        k = COCO_LABELS.index(o["label"]) if o["label"] in COCO_LABELS else K
        probs = np.eye(K + 1)[k].tolist()
        rows.append({
            "instance": o["instance"], "label": [*COCO_LABELS, "other"][k], "label_index": k,
            "probs": probs, "entropy": 0.0, "score": 1.0, "centre": o["centre"], "size": o["size"],
            "yaw": o["yaw"], "corners_observed": [True] * 8, "observations": 5, "views": 5,
            "first_seen": 0, "last_seen": 1, "session": 1, "status": "active",
        })  # fmt: skip
    d = root / "objects"
    d.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=OBJECTS.schema), d / "objects.parquet")
    (d / "manifest.json").write_text(json.dumps({"stage": "objects", "inputs": [str(scan)]}))
    return root


@pytest.mark.parametrize("kb", ["curated", "open-vocabulary"])
def test_places_from_true_objects(home: Path, tmp_path: Path, kb: str) -> None:
    root = truth_map(home, tmp_path / "map")
    semmap("places", root, root, "--places", home / "gt" / "places.json", "--set", f'kb="{kb}"', "-q")
    got = {r["place"]: r for r in pq.read_table(root / "places" / "places.parquet").to_pylist()}
    truth = {p["id"]: p["category"] for p in json.loads((home / "gt" / "places.json").read_text())["places"]}
    assert set(got) == set(truth)
    right = [got[p]["category"] == truth[p] for p in truth]
    assert np.mean(right) >= 0.75, {p: (got[p]["category"], truth[p]) for p in truth}
    for r in got.values():
        assert np.isclose(sum(r["probs"]), 1.0) and r["objects"] > 0 and len(r["drivers"]) > 0
        assert np.isclose(r["entropy"], -sum(p * np.log(p) for p in r["probs"] if p > 0))
    svg = (root / "places" / "floorplan.svg").read_text()
    assert all(got[p]["category"] in svg for p in truth)


def test_plan_views_respects_the_pan_unit(home: Path, tmp_path: Path) -> None:
    root = truth_map(home, tmp_path / "map")
    out = {}
    for policy in ("mdp", "fixed"):
        dst = tmp_path / f"views_{policy}.parquet"
        gt = home / "gt"
        semmap("places", "plan-views", root, "--path", gt / "trajectory.parquet", "--policy", policy,
               "--places", gt / "places.json", "--pan-speed-deg-s", 40, "--out", dst, "-q")  # fmt: skip
        out[policy] = pq.read_table(dst).to_pydict()
    pan, t = np.array(out["mdp"]["pan_deg"]), np.array(out["mdp"]["t"])
    assert np.all(np.abs(np.diff(pan)) <= 40 * np.diff(t) + 1e-6)
    assert np.all(np.abs(pan) <= 150 + 1e-9)
    assert np.all(np.array(out["fixed"]["pan_deg"]) == 0)
    assert np.std(pan) > 20  # the MDP looks around
    assert np.isclose(np.diff(t).mean(), 0.5)


def test_eval_places_report(home: Path, tmp_path: Path) -> None:
    """`places simulate` writes the traces, `eval places` scores them: the numbers are those of the
    simulation's own in-memory traces (truth taken from GT, not from the artifact)."""
    out = tmp_path / "out"
    semmap("places", "simulate", home, out, "-q")
    rows = pq.read_table(out / "places_sim" / "traces.parquet").to_pydict()
    assert list(dict.fromkeys(rows["policy"])) == list(POLICIES)
    report = json.loads(semmap("eval", "places", out, home, "--json", "-q"))
    assert set(report) == set(POLICIES)
    for p in POLICIES:
        assert 0 <= report[p]["final_accuracy"] <= 1 and 0 <= report[p]["mean_accuracy"] <= 1
        assert report[p]["places_visited"] == len(
            json.loads((home / "gt" / "places.json").read_text())["places"]
        )
    assert report["mdp"]["final_accuracy"] >= 0.75
    assert report["mdp"]["mean_accuracy"] > report["fixed"]["mean_accuracy"]
    for f in ("report.json", "report.md", "timeline.png"):
        assert (out / "eval" / "places" / f).is_file()
    config = resolve_config(SIM_CONFIG)
    world = load_world(home, config["step_s"], config["stops"])
    for p in ("mdp", "fixed"):
        direct = {k: v for k, v in policy_metrics(simulate(world, config, p)).items() if np.isfinite(v)}
        assert {k: report[p][k] for k in direct} == direct, p


def test_places_simulate_stage(home: Path, tmp_path: Path) -> None:
    """The stage's Python API: the traces of the configured policies; skipped when up to date, redone
    with force."""
    inputs = Inputs(Scan.open(home))
    config = resolve_config(SIM_CONFIG, values={"policies": ["fixed"]})
    result = run_simulation(inputs, tmp_path, config)
    assert not result.skipped and result.out_dir == tmp_path / "places_sim"
    rooms = json.loads((home / "gt" / "places.json").read_text())["places"]
    assert result.counts["policies"] == 1 and result.counts["places"] == len(rooms)
    traces = read_traces(result.out_dir)
    assert list(traces) == ["fixed"] and len(traces["fixed"]["t"]) == result.counts["steps"]
    assert run_simulation(inputs, tmp_path, config).skipped
    assert not run_simulation(inputs, tmp_path, config, force=True).skipped


def test_places_of_the_floor_plan_rooms(home: Path, tmp_path: Path) -> None:
    """With floorplan/ in MAP, its rooms are the places and its walls block the planner's view."""
    import shapely

    root = truth_map(home, tmp_path / "map")
    semmap("floorplan", home, root, "-q")
    semmap("places", root, root, "-q")
    rows = pq.read_table(root / "places" / "places.parquet").to_pylist()
    rooms = pq.read_table(root / "floorplan" / "rooms.parquet").to_pylist()
    assert [r["place"] for r in rows] == [r["room"] for r in rooms]
    truth = json.loads((home / "gt" / "places.json").read_text())["places"]
    right = []
    for r in rows:
        centre = shapely.Polygon(r["polygon"]).representative_point()
        (cat,) = [p["category"] for p in truth if shapely.Polygon(p["polygon"]).contains(centre)]
        right.append(r["category"] == cat)
    assert len(rows) >= 2 and np.mean(right) >= 2 / 3, [(r["category"], r["drivers"]) for r in rows]
    dst = tmp_path / "views.parquet"
    semmap("places", "plan-views", root, "--path", home / "gt" / "trajectory.parquet", "--out", dst, "-q")
    views = pq.read_table(dst).to_pydict()
    assert {p for p in views["place"] if p is not None} <= {r["room"] for r in rooms}
    artifacts = json.loads((tmp_path / "plan_views" / "manifest.json").read_text())["artifacts"]
    assert artifacts == {kind: str((root / kind).absolute()) for kind in ("floorplan", "places")}


def test_plan_views_stage_owns_its_caching(home: Path, tmp_path: Path) -> None:
    """plan_views_stage.run writes OUT/plan_views/ with a manifest: an unchanged rerun is skipped, `force`
    or another policy redoes it (and replaces the folder: one policy's table at a time)."""
    from pipelines.io.config import resolve_config
    from pipelines.places import CONFIG
    from pipelines.places.plan_views_stage import Inputs, run

    root = truth_map(home, tmp_path / "map")
    path, places = home / "gt" / "trajectory.parquet", home / "gt" / "places.json"
    inputs = Inputs.of_map(root, path, places)
    assert inputs.places is None  # MAP/places does not exist yet: nothing known
    config = resolve_config(CONFIG, values={"policy": "fixed"})
    first = run(inputs, tmp_path / "out", config)
    stage_dir = tmp_path / "out" / "plan_views"
    assert first.out_dir == stage_dir and not first.skipped
    assert pq.read_table(stage_dir / "views_fixed.parquet").num_rows == first.counts["steps"]
    manifest = json.loads((stage_dir / "manifest.json").read_text())
    assert {str(path.absolute()), str(places.absolute())} <= set(manifest["inputs"])
    assert manifest["artifacts"] == {"floorplan": None, "places": None}  # MAP has neither
    again = run(inputs, tmp_path / "out", config)
    assert again.skipped and again.counts == first.counts
    assert not run(inputs, tmp_path / "out", config, force=True).skipped
    other = run(inputs, tmp_path / "out", {**config, "policy": "rotating"})
    assert not other.skipped
    assert sorted(p.name for p in stage_dir.glob("views_*")) == ["views_rotating.parquet"]
