"""`semmap objects SCAN OUT --backend boxes|voxels`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.errors import ConfigError
from pipelines.io.config import describe, resolve_config
from pipelines.objects.boxes import boxes_config
from pipelines.objects.boxes.boxes_config import BACKEND_BOXES, BACKEND_VOXELS
from pipelines.objects.voxels import voxels_config
from semmap_cli.options import (
    config_options,
    detections_option,
    force_option,
    preset_option,
    strict_option,
)
from semmap_cli.ui import Ui, command


@click.command(
    "objects",
    help=f"""Build an object instance map from the scan's detections into OUT/objects/
(--detections OUT/detections: the refined detections of `semmap refine-detections`).

Backend boxes (LTC-Mapping): each detection becomes a gravity-aligned 3D box from its mask and depth,
whose corners carry visibility flags (inside the image, not occluded, not cut by the image border,
not hidden behind the object itself); detections join map objects by the mean distance of the corners
observed in both and 3D IoU, partial views are fused and duplicates merged, class distributions fused
over time, and objects that should be visible but are not detected are forgotten. With --map OUT1
the map of an earlier session is loaded and updated (moved or removed objects leave it, new ones
enter). Frames are streamed; pose covariances (frames.parquet pose_cov) gate and weight the fusion.

\b
Presets: ltc (default), naive (the baseline: 3D IoU association, no visibility flags, no merging,
no non-detections). Keys (--set key=value; see docs/objects.md):
{describe(boxes_config.CONFIG)}

Backend voxels (Voxeland, docs/voxels.md): a sparse voxel map (default 5 cm) with occupancy and
free space from depth; each cleaned mask votes for an instance in its voxels (a Dirichlet per voxel
over instances and background), each detection's class scores are evidence for its instance's
category (a Dirichlet per instance); quantified uncertainty lists the instances to re-observe or
re-classify (reobserve.parquet), and with --disambiguate URL --vlm-model NAME a vision-language model
(any OpenAI-compatible chat endpoint, e.g. Ollama's http://localhost:11434/v1 with llava) is shown the
uncertain ones and its answers become evidence. Presets: voxeland (default), majority and hard
(baselines). Keys: docs/voxels.md.

\b
Example:
  semmap objects example_data/home3 out/home3
  semmap objects example_data/home3 out/home3-voxels --backend voxels
  semmap refine-detections example_data/home3 out/home3
  semmap objects example_data/home3 out/home3 --detections out/home3/detections
  semmap synth out/visits --preset tiny --frames 40 --sessions 2 --change 0.2
  semmap objects out/visits/session1 out/s1
  semmap objects out/visits/session2 out/s2 --map out/s1
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--backend",
    type=click.Choice(boxes_config.CONFIG["backend"].choices),
    default=BACKEND_BOXES,
    show_default=True,
    help="Object primitive.",
)
@click.option(
    "--map",
    "map_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="An earlier run's OUT (or OUT/objects): update its map with this scan (a later session).",
)
@detections_option
@preset_option({*boxes_config.PRESETS, *voxels_config.PRESETS})
@click.option(
    "--disambiguate",
    metavar="URL",
    default=None,
    help="voxels: OpenAI-compatible vision chat endpoint asked about uncertain instances.",
)
@click.option("--vlm-model", metavar="NAME", default=None, help="voxels: the model --disambiguate asks.")
@config_options
@force_option("OUT/objects")
@strict_option
@command
def objects(
    scan: Path,
    out: Path,
    backend: str,
    map_dir: Path | None,
    detections: Path | None,
    preset: str | None,
    disambiguate: str | None,
    vlm_model: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.io.inputs import DetectionsSource
    from pipelines.io.scan_reader import Scan
    from pipelines.objects.backends import get_backend
    from pipelines.objects.objects_stage import Inputs, floorplan_in, run  # the mappers load only here

    chosen = get_backend(backend)
    preset = preset or chosen.default_preset
    vlm = {"disambiguate": disambiguate, "vlm_model": vlm_model}
    if any(v is not None for v in vlm.values()) and backend != BACKEND_VOXELS:
        raise ConfigError(
            "--disambiguate", f"only the {BACKEND_VOXELS} backend disambiguates (--backend voxels)"
        )
    flags = {**vlm, "backend": backend}
    config = resolve_config(chosen.config, chosen.presets, preset, config_file, overrides, values=flags)
    opened = Scan.open(scan)
    source = DetectionsSource.resolve(detections, opened.root)
    inputs = Inputs(opened, source, floorplan_in(out), map_dir)
    result = run(inputs, out, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"object map of {opened.meta.name}",
        result,
        [
            ("backend / preset", f"{c.get('backend')} / {preset}"),
            ("session", c.get("session")),
            ("frames", f"{c.get('frames')} ({c.get('skipped_frames', 0)} skipped)"),
            ("detections mapped", c.get("observations")),
            ("objects", f"{c.get('objects')} in the map, {c.get('removed_objects')} removed"),
            ("merged duplicates", c.get("merged", 0)),
            *(
                [("to re-observe / re-classify", f"{c.get('reobserve')} / {c.get('reclassify')}")]
                if c.get("backend") == BACKEND_VOXELS
                else []
            ),
            ("frames/s (mapping only)", c.get("fps_compute")),
            ("time (s)", t.get("total")),
        ],
    )
