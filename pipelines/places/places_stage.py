"""The `places` stage: categorize every place of a map from the objects mapped inside it, into
OUT/places/ (places.parquet; floorplan.svg and floorplan.png, the places named by category). Places: a
polygon file, else the floor plan's rooms, else the whole map as one place.

`strict` is accepted like every stage's, but there is nothing to skip: a broken objects row (a centre
that is not finite, a score outside [0, 1], probs that are not finite or negative) already fails the
run with BadInputError, strict or not. The progress ticks once per place categorized."""

from __future__ import annotations

from dataclasses import dataclass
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
    floorplan_dir,
    objects_dir,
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


@dataclass(frozen=True)
class Inputs:
    """What the places stage reads: the objects folder (MAP/objects), the floor plan folder (MAP/floorplan:
    its rooms are the places unless `places_file` gives them, its walls are drawn; None: none), the
    places file (JSON polygons; None: the floor plan's rooms, else the whole map as one place)."""

    objects: Path
    floorplan: Path | None = None
    places_file: Path | None = None

    @classmethod
    def of_map(cls, map_dir: Path, places_file: Path | None = None) -> Inputs:
        """The inputs of a MAP folder (`semmap places MAP`): its objects/ and, when finished, floorplan/."""
        return cls(objects_dir(map_dir), floorplan_dir(map_dir), places_file)


def run(
    inputs: Inputs,
    out_dir: Path,
    config: dict,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    force: bool = False,
) -> StageResult:
    """Categorize the places of the mapped objects into OUT/places/."""
    objects = read_objects(inputs.objects)
    plan = inputs.floorplan
    read = [inputs.objects] + ([plan] if plan else [])
    # the chain upstream: the objects folder's manifest names the detections it was built from
    artifacts = {map_objects.STAGE_DIR: inputs.objects, floorplan.STAGE_DIR: plan}
    if inputs.places_file is not None:
        places, source = read_places_file(inputs.places_file), "file"
        read.append(inputs.places_file)
    else:
        places, source = read_rooms(plan), "floorplan"
        if places is None:
            if not len(objects.label):
                raise BadInputError(inputs.objects, "no active objects and no rooms: nothing to categorize")
            places, source = whole_map(objects), "whole map"
    record = {**config, "places_source": source}
    with StageOutput(out_dir, STAGE, record, inputs=read, artifacts=artifacts, force=force) as st:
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
            read_walls(plan),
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
