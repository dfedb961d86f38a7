"""The `places` stage: categorize every place of a map from the objects mapped inside it, into
OUT/places/ (places.parquet; floorplan.svg and floorplan.png, the places named by category). Places: a
polygon file, else the floor plan's rooms, else the whole map as one place.

`strict` is accepted like every stage's, but there is nothing to skip: a broken objects row (a centre
that is not finite, a score outside [0, 1], probs that are not finite or negative) already fails the
run with BadInputError, strict or not. The progress ticks once per place categorized."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.errors import BadInputError
from pipelines.io.artifacts import StageOutput
from pipelines.io.inputs import Input
from pipelines.io.stage import Progress, SilentProgress, StageResult
from pipelines.io.tables import floorplan
from pipelines.io.tables import objects as map_objects
from pipelines.io.tables.places import PNG, STAGE_DIR, SVG
from pipelines.places.artifacts import (
    PlaceResult,
    write_pictures,
    write_places,
)
from pipelines.places.categorize import label_rows, object_evidence, posterior
from pipelines.places.geometry import Places
from pipelines.places.knowledge import knowledge_base
from pipelines.places.mapio import (
    read_objects,
    read_places_file,
    read_rooms,
    read_walls,
    whole_map,
)

STAGE = STAGE_DIR
INPUTS = (Input(map_objects.STAGE_DIR), Input(floorplan.STAGE_DIR, optional=True))  # MAP/objects, /floorplan
OUTPUTS = (STAGE,)
DRIVERS = 3


def categorize_places(
    places: Places, objects, config: dict, progress: Progress | None = None
) -> list[PlaceResult]:
    """The posterior of each place from the objects whose centre lies in it, and its top drivers: the
    objects whose evidence for the winning category over the mean of the others is largest."""
    kb = knowledge_base(config["kb"], tuple(config["categories"]), config["kb_temperature"])
    rows = label_rows(kb, objects.labels)
    keep = objects.score >= config["min_score"]
    lam = object_evidence(objects.probs, rows, objects.score, config["unusual_object_rate"])
    where = places.locate(objects.centre[:, :2])
    C = rows.shape[1]
    out = []
    progress = progress or SilentProgress()
    progress.start(len(places), "places")
    for i in range(len(places)):
        sel = np.flatnonzero(keep & (where == i))
        probs = posterior(lam[sel], C)
        k = int(np.argmax(probs))
        log = np.log(lam[sel])
        lift = log[:, k] - (log.sum(axis=1) - log[:, k]) / max(C - 1, 1)
        order = sel[np.argsort(-lift)][:DRIVERS]
        drivers = [f"{objects.label[j]} ({lift[np.flatnonzero(sel == j)[0]]:+.2f})" for j in order]
        out.append(PlaceResult(probs, len(sel), drivers))
        progress.advance()
    progress.finish()
    return out


def run(
    map_dir: str | Path,
    out_root: str | Path,
    config: dict,
    progress: Progress | None = None,
    *,
    places_file: str | Path | None = None,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Categorize the places of MAP (its objects/ and, when there, floorplan/) into OUT/places/."""
    map_dir = Path(map_dir)
    objects = read_objects(map_dir)
    objects_dir, plan_dir = map_dir / map_objects.STAGE_DIR, map_dir / floorplan.STAGE_DIR
    plan = plan_dir if plan_dir.is_dir() else None
    inputs = [objects_dir] + ([plan] if plan else [])
    # the chain upstream: the objects folder's manifest names the detections it was built from
    artifacts = {map_objects.STAGE_DIR: objects_dir, floorplan.STAGE_DIR: plan}
    if places_file is not None:
        places, source = read_places_file(Path(places_file)), "file"
        inputs.append(Path(places_file))
    else:
        places, source = read_rooms(map_dir), "floorplan"
        if places is None:
            if not len(objects.label):
                raise BadInputError(objects_dir, "no active objects and no rooms: nothing to categorize")
            places, source = whole_map(objects), "whole map"
    record = {**config, "places_source": source}
    with StageOutput(out_root, STAGE, record, inputs=inputs, artifacts=artifacts, force=force) as st:
        if st.up_to_date:
            return st.result
        results = categorize_places(places, objects, config, progress)
        cats = list(config["categories"])
        write_places(st.dir, places, cats, results)
        write_pictures(
            [SVG.path(st.dir), PNG.path(st.dir)],
            places,
            cats,
            results,
            read_walls(map_dir),
            objects.centre[:, :2],
            objects.label,
        )
        st.counts.update({
            "places": len(places), "places_source": source, "objects": len(objects.label),
            "objects_in_places": int(sum(r.objects for r in results)),
            "categorized": int(sum(r.objects > 0 for r in results)),
            "categories": {str(pid): cats[int(np.argmax(r.probs))] if r.objects else None
                           for pid, r in zip(places.ids, results, strict=True)},
        })  # fmt: skip
    return st.result
