"""`semmap places plan-views`: a pan schedule along a robot path (no detections: what is known of the
places is what MAP/places/places.parquet says, uniform otherwise)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from pipelines.errors import BadInputError
from pipelines.io.inputs import SCAN, Input
from pipelines.io.labels import COCO_LABELS
from pipelines.io.stage import StageResult
from pipelines.io.tables import floorplan
from pipelines.io.tables.places import PLACES, STAGE_DIR
from pipelines.places.artifacts import write_views
from pipelines.places.geometry import Places
from pipelines.places.knowledge import knowledge_base
from pipelines.places.mapio import read_places_file, read_rooms, read_walls
from pipelines.places.path import load_path
from pipelines.places.schedule import run_schedule
from pipelines.places.viewmodel import ViewModel

VIEWS = "views"  # the views table of a pipeline's plan-views (OUT/plan_views/)
# the scan (its poses: the default robot path), MAP/floorplan (rooms, walls), what MAP/places knows
INPUTS = (Input(SCAN), Input(floorplan.STAGE_DIR), Input(STAGE_DIR, optional=True))
OUTPUTS = (VIEWS,)


def known_beliefs(map_dir: Path, places: Places, categories: list[str]) -> np.ndarray:
    """(P, C) what MAP/places/places.parquet says of each place (matched by id), uniform elsewhere."""
    belief = np.full((len(places), len(categories)), 1.0 / len(categories))
    folder = Path(map_dir) / STAGE_DIR
    if not PLACES.path(folder).is_file():
        return belief
    for row in PLACES.read(folder, ["place", "objects", "categories", "probs"]).to_pylist():
        if row["place"] in places.ids and row["objects"] > 0 and row["categories"] == categories:
            belief[places.ids.index(row["place"])] = row["probs"]
    return belief


def plan_views(
    map_dir: str | Path, path_file: str | Path, out_file: str | Path, config: dict, *, places_file=None
) -> StageResult:
    """Plan and write the views table; its counts are the summary (out: the table, policy, steps, places,
    mean |pan|, plan time per step), its timings_s the total."""
    t0 = time.perf_counter()
    map_dir, out_file = Path(map_dir), Path(out_file)
    places = read_places_file(Path(places_file)) if places_file is not None else read_rooms(map_dir)
    if places is None:
        raise BadInputError(
            map_dir / floorplan.STAGE_DIR, "no rooms to plan for (run semmap floorplan, or give --places)"
        )
    path = load_path(path_file, config["step_s"])
    categories = list(config["categories"])
    kb = knowledge_base(config["kb"], tuple(categories), config["kb_temperature"])
    belief = known_beliefs(map_dir, places, categories)
    model = ViewModel(places, read_walls(map_dir), path.xy, path.yaw, config)
    t1 = time.perf_counter()
    pans, gains = run_schedule(
        config["policy"], model, config, path.step_s, kb.likelihoods(COCO_LABELS), lambda: belief
    )
    plan_s = time.perf_counter() - t1
    place = [int(places.ids[i]) if i >= 0 else None for i in model.step_place]
    out_file.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_file.with_name(f".{out_file.name}.tmp-{os.getpid()}")
    try:
        write_views(tmp, path.t, path.xy, path.yaw, pans, place, gains)
        os.replace(tmp, out_file)
    finally:
        tmp.unlink(missing_ok=True)
    counts = {
        "out": str(out_file),
        "policy": config["policy"],
        "steps": len(path),
        "places": len(places),
        "mean_abs_pan_deg": round(float(np.degrees(np.abs(pans)).mean()), 2),
        "plan_ms_per_step": round(1000 * plan_s / len(path), 3),
    }
    return StageResult("plan_views", out_file.parent, counts, {"total": round(time.perf_counter() - t0, 3)})
