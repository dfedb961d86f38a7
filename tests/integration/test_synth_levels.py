"""Layouts with a step down into a garage, a door-less passage and a closet: rendered, planned, scored."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pytest
from click.testing import CliRunner

from eval.floorplan import CONFIG, load_ground_truth, score
from pipelines.io.config import resolve_config
from pipelines.synth import synth_stage
from pipelines.synth.layout import Layout
from pipelines.synth.procedural import Furnisher
from pipelines.synth.render import raycasting_scene
from pipelines.synth.scene import STUFF_FLOOR, STUFF_WALL, build_scene
from pipelines.synth.synth_config import PRESETS, SPEC
from pipelines.synth.trajectory import plan_route
from semmap_cli.main import cli

GARAGE, CLOSET = 3, 4
RADIUS = ["robot_radius=0.32"]  # a 0.64 m robot: the closet (0.65 m clear, 0.65 m door) is too narrow


def _wall(i: int, a: tuple, b: tuple, t: float, rooms: list[int], *openings: tuple) -> dict:
    ops = [{"id": o[0], "kind": o[1], "along": list(o[2]), "z": list(o[3])} for o in openings]
    return {"id": i, "start": list(a), "end": list(b), "thickness": t, "height": 2.6, "rooms": rooms,
            "openings": ops}  # fmt: skip


def step_layout() -> dict:
    """Living room (1) ↔ kitchen (2) through an archway; a garage (3) one 15 cm step down through a door
    from its floor (a riser closes the step); a 0.8 × 1.0 m closet (4) off the kitchen, 0.65 m door."""
    rooms = [
        {"id": 1, "category": "living room", "polygon": [[0, 0], [5, 0], [5, 4], [0, 4]], "height": 2.6},
        {"id": 2, "category": "kitchen", "polygon": [[5, 0], [8, 0], [8, 4], [5, 4]], "height": 2.6},
        {"id": 3, "category": "garage", "polygon": [[0, 4], [5, 4], [5, 8], [0, 8]], "height": 2.6,
         "floor_z": -0.15},
        {"id": 4, "category": "closet", "polygon": [[5, 4], [5.8, 4], [5.8, 5], [5, 5]], "height": 2.6},
    ]  # fmt: skip
    window = (0.9, 2.1)
    walls = [
        _wall(1, (0, 0), (5, 0), 0.2, [1], (1, "window", (1.5, 3.0), window)),
        _wall(2, (5, 0), (8, 0), 0.2, [2]),
        _wall(3, (8, 0), (8, 4), 0.2, [2], (2, "window", (1.0, 2.5), window)),
        _wall(4, (5, 4), (5.8, 4), 0.1, [2, 4], (3, "door", (0.075, 0.725), (0, 2.0))),
        _wall(5, (5.8, 4), (8, 4), 0.2, [2]),
        _wall(6, (5, 0), (5, 4), 0.1, [1, 2], (4, "passage", (1.5, 2.7), (0, 2.2))),
        _wall(7, (0, 4), (5, 4), 0.1, [1, 3], (5, "door", (2.0, 3.0), (-0.15, 2.05))),
        _wall(8, (0, 0), (0, 4), 0.2, [1]),
        _wall(9, (0, 4), (0, 8), 0.2, [3]),
        _wall(10, (0, 8), (5, 8), 0.2, [3], (6, "window", (1.0, 3.0), (1.0, 2.0))),
        _wall(11, (5, 4), (5, 5), 0.1, [3, 4]),
        _wall(12, (5, 5), (5, 8), 0.2, [3]),
        _wall(13, (5.8, 4), (5.8, 5), 0.2, [4]),
        _wall(14, (5, 5), (5.8, 5), 0.2, [4]),
    ]
    objects = [  # a box on the garage's floor and one in the closet: seen through the doors only
        {"instance": 1, "label": "car", "centre": [2.5, 6.5, 0.6], "size": [1.8, 1.2, 1.5], "room": 3},
        {"instance": 2, "label": "suitcase", "centre": [5.4, 4.6, 0.3], "size": [0.4, 0.2, 0.6], "room": 4},
    ]  # fmt: skip
    return {
        "format": "semmap-layout/1",
        "name": "step-home",
        "rooms": rooms,
        "walls": walls,
        "objects": objects,
    }


@pytest.fixture(scope="module")
def layout_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("levels") / "layout.json"
    path.write_text(json.dumps(step_layout()))
    return path


def _first_hit(layout: Layout, origin: tuple, direction: tuple) -> tuple[float, int, int]:
    """Distance, stuff class and element ref of the first surface along one ray (inf, -1, -1: none)."""
    mesh = build_scene(layout)
    hit = raycasting_scene(mesh.vertices, mesh.triangles).cast_rays(
        o3d.core.Tensor(np.array([[*origin, *direction]], np.float32))
    )
    t = float(hit["t_hit"].numpy()[0])
    if not np.isfinite(t):
        return t, -1, -1
    element = mesh.tri_element[int(hit["primitive_ids"].numpy()[0])]
    return t, int(mesh.stuff[element]), int(mesh.ref[element])


def test_floors_step_and_walls_render_from_their_bottom(layout_file: Path) -> None:
    layout = Layout.load(layout_file)
    assert layout.wall_bottom(layout.walls[6]) == -0.15 and layout.wall_top_floor(layout.walls[6]) == 0.0
    # the garage floor lies at its floor_z
    assert _first_hit(layout, (1.0, 6.0, 1.0), (0, 0, -1))[:2] == pytest.approx((1.15, STUFF_FLOOR))
    # from the garage floor towards the living room, under the door: the riser, not the void under the
    # living room's floor
    t, stuff, ref = _first_hit(layout, (2.5, 5.0, -0.07), (0, -1, 0))
    assert (stuff, ref) == (STUFF_WALL, 7) and t == pytest.approx(1.0 - 0.005, abs=1e-4)
    # the garage's exterior walls reach down to its floor
    assert _first_hit(layout, (2.5, 5.5, -0.1), (-1, 0, 0))[1:] == (STUFF_WALL, 9)
    # the archway is a hole: from the living room straight into the kitchen's far wall
    t, stuff, ref = _first_hit(layout, (4.0, 2.1, 0.5), (1, 0, 0))
    assert (stuff, ref) == (STUFF_WALL, 3) and t == pytest.approx(3.9, abs=1e-3)


def test_robot_skips_the_garage_and_the_closet(layout_file: Path) -> None:
    layout = Layout.load(layout_file)
    cfg = resolve_config(SPEC, PRESETS, "tiny", overrides=RADIUS)
    route = plan_route(layout, cfg, 0)
    inside = {}
    for room in layout.rooms:
        contour = np.asarray(room.polygon, np.float32)
        depth = [cv2.pointPolygonTest(contour, (float(x), float(y)), True) for x, y in route.dense]
        inside[room.id] = max(depth) > 0.2  # the path goes well into the room
    assert inside == {1: True, 2: True, GARAGE: False, CLOSET: False}
    # the furnisher places nothing where the robot cannot see it from inside, and does not fail
    rooms = tuple(r if r.id < GARAGE else replace(r, category="office") for r in layout.rooms)
    placed = Furnisher(Layout("f", rooms, layout.walls), cfg, np.random.default_rng(0)).furnish()
    assert placed and {o.room for o in placed} <= {1, 2}


def test_synth_writes_levels_and_the_truth_scores_perfectly(layout_file: Path, tmp_path: Path) -> None:
    overrides = [f"layout='{layout_file}'", *RADIUS, "detector='none'", "gt_points_per_m2=20.0", "frames=20"]
    cfg = resolve_config(SPEC, PRESETS, "tiny", overrides=overrides)
    synth_stage.run(synth_stage.Inputs(), tmp_path / "scan", cfg)
    plan = json.loads((tmp_path / "scan" / "gt" / "floorplan.json").read_text())
    assert [r.get("floor_z") for r in plan["rooms"]] == [0.0, 0.0, -0.15, 0.0]
    assert plan["walls"][6]["rooms"] == [1, 3]
    assert plan["walls"][5]["openings"][0]["kind"] == "passage"
    gt = load_ground_truth(tmp_path / "scan")
    assert [q.z0 for q in gt.walls][6:12] == [-0.15, 0.0, -0.15, -0.15, -0.15, -0.15]
    assert [q.kind for q in gt.openings].count("door") == 3  # two doors and the passage
    report, _ = score(gt, gt, {k: p.default for k, p in CONFIG.items()})
    for element in ("walls", "doors", "windows"):
        assert report[element]["f1_25"] == report[element]["f1_50"] == 1.0
    assert report["rooms"]["f1"] == report["corners"]["f1"] == 1.0
    assert report["azimuth_error_deg"] == report["offset_error_m"] == report["thickness_mae_all_m"] == 0.0


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["rooms"][2].update(floor_z=[0]), "room 3 floor_z must be a finite number"),
        (lambda d: d["rooms"][2].update(floor_z=3.0), "room 3: height must lie above its floor"),
        (lambda d: d["walls"][6].update(rooms=[1, 3, 2]), "wall 7: rooms must name one or two different"),
        (lambda d: d["walls"][6].update(rooms=[1, 9]), "wall 7: unknown rooms [9]"),
        (lambda d: d["walls"][6]["openings"][0].update(z=[-0.3, 2.0]), "opening 5: z [-0.3, 2.0] must lie"),
    ],
)
def test_cli_names_bad_level_keys(tmp_path: Path, edit, message: str) -> None:
    data = step_layout()
    edit(data)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = CliRunner().invoke(
        cli, ["synth", str(tmp_path / "never"), "--layout", str(bad), "--detector", "none"]
    )
    assert res.exit_code == 2
    assert len(res.output.strip().splitlines()) == 1 and str(bad) in res.output and message in res.output
    assert not (tmp_path / "never").exists()


def test_old_floor_plans_without_levels_still_load(tmp_path: Path) -> None:
    """A floorplan.json written before floor_z and walls' rooms: every wall rises from z = 0."""
    data = step_layout()
    for room in data["rooms"]:
        room.pop("floor_z", None)
    for wall in data["walls"]:
        wall.pop("rooms")
        for o in wall["openings"]:
            o["z"][0] = max(o["z"][0], 0.0)
    (tmp_path / "gt").mkdir()
    (tmp_path / "gt" / "floorplan.json").write_text(json.dumps(data))
    plan = load_ground_truth(tmp_path)
    assert {q.z0 for q in plan.walls} == {0.0} and len(plan.walls) == 14 and len(plan.openings) == 6


def test_no_viewpoint_behind_a_door_narrower_than_the_robot(tmp_path: Path) -> None:
    """A 1.4 × 1.4 m closet behind a 0.45 m door: roomy inside, unreachable. The planner used to give it
    a viewpoint and drive through the wall to it; now the path keeps its clearance and stays out."""
    data = step_layout()
    data["rooms"][3]["polygon"] = [[5, 4], [6.4, 4], [6.4, 5.4], [5, 5.4]]
    walls = {w["id"]: w for w in data["walls"]}
    walls[4]["end"], walls[4]["openings"][0]["along"] = [6.4, 4], [0.3, 0.75]
    walls[5]["start"] = walls[13]["start"] = [6.4, 4]
    walls[11]["end"] = walls[12]["start"] = walls[14]["start"] = [5, 5.4]
    walls[13]["end"] = walls[14]["end"] = [6.4, 5.4]
    path = tmp_path / "closet.json"
    path.write_text(json.dumps(data))
    layout = Layout.load(path)
    cfg = resolve_config(SPEC, PRESETS, "tiny")
    route = plan_route(layout, cfg, 0)
    clearance = route.grid.clearance(route.grid.free_space(layout, 1.0 + cfg["camera_height"]))
    col, row = np.round(route.grid.to_px(route.dense)).astype(int).T
    assert clearance[row, col].min() >= 0.8 * cfg["robot_radius"]
    contour = np.asarray(data["rooms"][3]["polygon"], np.float32)
    assert max(cv2.pointPolygonTest(contour, (float(x), float(y)), True) for x, y in route.dense) < 0.2
