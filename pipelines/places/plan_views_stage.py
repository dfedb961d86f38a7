"""The `plan-views` stage: a pan schedule along a robot path into OUT/plan_views/views_POLICY.parquet (no
detections: what is known of the places is what MAP/places/places.parquet says, uniform otherwise).

`strict` is accepted like every stage's, but there is nothing to skip: a broken path or places file
already fails the run with BadInputError. The progress ticks once per path step planned."""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput
from pipelines.io.inputs import SCAN, Input
from pipelines.io.labels import COCO_LABELS
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables import floorplan
from pipelines.io.tables.places import PLACES, STAGE_DIR, views
from pipelines.places.artifacts import write_views
from pipelines.places.geometry import Places
from pipelines.places.knowledge import knowledge_base
from pipelines.places.mapio import finished, read_places_file, read_rooms, read_walls
from pipelines.places.path import load_path
from pipelines.places.schedule import run_schedule
from pipelines.places.viewmodel import ViewModel

STAGE = "plan_views"  # OUT/plan_views/
VIEWS = "views"  # the kind of its views table
# the scan (its poses: the default robot path), MAP/floorplan (rooms, walls), what MAP/places knows
INPUTS = (Input(SCAN), Input(floorplan.STAGE_DIR), Input(STAGE_DIR, optional=True))
OUTPUTS = (VIEWS,)


@dataclass(frozen=True)
class Inputs:
    """What plan-views reads: the robot path table (t, x, y, yaw, or a scan's frames.parquet poses), the
    floor plan folder (MAP/floorplan: its rooms are the places unless `places_file` gives them, its walls
    block the view; one without a manifest gives neither), the places folder (MAP/places: what is known
    of each place; None: nothing) and the places file (JSON polygons; None: the floor plan's rooms)."""

    path: Path
    floorplan: Path
    places: Path | None = None
    places_file: Path | None = None

    @classmethod
    def of_map(cls, map_dir: Path, path: Path, places_file: Path | None = None) -> Inputs:
        """The inputs of a MAP folder (`semmap places plan-views MAP`): its floorplan/ and, when it holds
        places.parquet, places/."""
        known = Path(map_dir) / STAGE_DIR
        places = known if PLACES.path(known).is_file() else None
        return cls(Path(path), Path(map_dir) / floorplan.STAGE_DIR, places, places_file)


def known_beliefs(places_dir: Path | None, places: Places, categories: list[str]) -> np.ndarray:
    """(P, C) what places_dir/places.parquet says of each place (matched by id), uniform elsewhere."""
    belief = np.full((len(places), len(categories)), 1.0 / len(categories))
    if places_dir is None:
        return belief
    for row in PLACES.read(places_dir, ["place", "objects", "categories", "probs"]).to_pylist():
        if row["place"] in places.ids and row["objects"] > 0 and row["categories"] == categories:
            belief[places.ids.index(row["place"])] = row["probs"]
    return belief


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Plan the pan schedule of `config["policy"]` along the path into OUT/plan_views/ (skipped when up to
    date unless `force`); counts: policy, steps, places, mean |pan|, plan time per step."""
    progress = progress or SilentProgress()
    if inputs.places_file is not None:
        places = read_places_file(inputs.places_file)
    else:
        places = read_rooms(inputs.floorplan)
    if places is None:
        raise BadInputError(inputs.floorplan, "no rooms to plan for (run semmap floorplan, or give --places)")
    path = load_path(inputs.path, config["step_s"])
    read = [inputs.path, inputs.floorplan] + [p for p in (inputs.places_file, inputs.places) if p]
    artifacts = {floorplan.STAGE_DIR: finished(inputs.floorplan), STAGE_DIR: inputs.places}
    with StageOutput(out_dir, STAGE, config, inputs=read, artifacts=artifacts, force=force) as st:
        if st.up_to_date:
            return st.result
        categories = list(config["categories"])
        kb = knowledge_base(config["kb"], tuple(categories), config["kb_temperature"])
        belief = known_beliefs(inputs.places, places, categories)
        model = ViewModel(places, read_walls(inputs.floorplan), path.xy, path.yaw, config)
        t = time.perf_counter()
        progress.start(len(path), "pan schedule")
        pans, gains = run_schedule(
            config["policy"], model, config, path.step_s, kb.likelihoods(COCO_LABELS), lambda: belief,
            lambda k, pan: progress.advance(),
        )  # fmt: skip
        progress.finish()
        plan_s = time.perf_counter() - t
        place = [int(places.ids[i]) if i >= 0 else None for i in model.step_place]
        write_views(views(config["policy"]).path(st.dir), path.t, path.xy, path.yaw, pans, place, gains)
        st.counts.update({
            "policy": config["policy"], "steps": len(path), "places": len(places),
            "mean_abs_pan_deg": round(float(np.degrees(np.abs(pans)).mean()), 2),
            "plan_ms_per_step": round(1000 * plan_s / len(path), 3),
        })  # fmt: skip
        st.timings_s["plan"] = round(plan_s, 3)
    return st.result


def export_views(stage_dir: Path, policy: str, dst: Path) -> None:
    """Copy the views table of `policy` from a plan-views folder to `dst` (`semmap places plan-views
    --out`), atomically: a temporary sibling renamed into place."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.tmp-{os.getpid()}")
    try:
        shutil.copyfile(views(policy).path(stage_dir), tmp)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
