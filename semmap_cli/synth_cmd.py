"""`semmap synth OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import describe, resolve_config
from pipelines.synth.synth_config import DEFAULT_PRESET, DETECTORS, POSE_MODELS, PRESETS, SPEC
from semmap_cli.options import config_options, force_option
from semmap_cli.ui import Ui, command


@click.command(
    "synth",
    help=f"""Generate a synthetic RGB-D scan with exact ground truth.

Procedural homes and offices (or a given layout file) are rendered along a robot's drive with a
Kinect-like depth model, noisy poses with their covariance, a simulated detector and gt/ (floor
plan, objects, instances, places, exact trajectory). Every key is documented in docs/synth.md;
`--set help=1` lists them.

\b
Presets: {", ".join(PRESETS)} (default {DEFAULT_PRESET})

\b
Example:
  semmap synth out/home --preset tiny --seed 3
  semmap synth out/office --preset office8 --poses drifting --detector harsh \\
      --frames 40 --width 160 --height 120
  semmap synth out/plan --layout example_data/home3/gt/layout.json --set depth_noise=false --preset tiny
""",
)
@click.argument("out", type=click.Path(path_type=Path))
@click.option("--preset", default=DEFAULT_PRESET, show_default=True, type=click.Choice(list(PRESETS)))
@click.option("--seed", type=int, default=None, help="Random seed (default 0).")
@click.option("--layout", "layout_file", type=click.Path(path_type=Path), help="Render this layout file.")
@click.option("--poses", type=click.Choice(POSE_MODELS), help="Pose noise model (default amcl-like).")
@click.option("--detector", type=click.Choice(DETECTORS), help="Simulated detector (default realistic).")
@click.option("--frames", type=click.IntRange(min=2), help="Number of frames over the whole drive.")
@click.option("--width", type=click.IntRange(min=8), help="Image width (px).")
@click.option("--height", type=click.IntRange(min=8), help="Image height (px).")
@click.option("--sessions", type=click.Choice(["1", "2"]), help="2: OUT/session1 and OUT/session2.")
@click.option("--change", type=click.FloatRange(0, 1), help="Share of objects changed between sessions.")
@config_options
@force_option("OUT")
@command
def synth(
    out: Path,
    preset: str,
    seed: int | None,
    layout_file: Path | None,
    poses: str | None,
    detector: str | None,
    frames: int | None,
    width: int | None,
    height: int | None,
    sessions: str | None,
    change: float | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    ui: Ui,
) -> None:
    if any(o.split("=", 1)[0] == "help" for o in overrides):
        click.echo(describe(SPEC))
        return
    flags = {
        "seed": seed,
        "layout": None if layout_file is None else str(layout_file),
        "poses": poses,
        "detector": detector,
        "frames": frames,
        "width": width,
        "height": height,
        "sessions": None if sessions is None else int(sessions),
        "change": change,
    }
    config = resolve_config(SPEC, PRESETS, preset, config_file, overrides, values=flags)
    from pipelines.synth import synth_stage  # the renderer stack loads only when synth runs

    result = synth_stage.run(synth_stage.Inputs(), out, config, ui.progress(), force=force)
    summary = {"out": str(result.out_dir), **result.counts}
    for s in summary["sessions"]:
        ui.table(
            f"synthetic scan → {s['path']}",
            [
                (
                    "layout",
                    f"{summary['layout']}: {summary['rooms']} rooms, {summary['walls']} walls, "
                    f"{summary['openings']} openings, {summary['objects']} objects",
                ),
                ("frames", f"{s['frames']} over {s['duration_s']:.1f} s"),
                ("poses", s["poses"]),
                ("detector", s["detector"]),
                ("detections", s["detections"].get("rows") if s["detections"] else None),
                ("never seen", "; ".join(f"{k} {v}" for k, v in s["unseen"].items()) or "nothing"),
                ("render speed (frames/s)", s["fps"]),
                ("time (s)", round(s["time_s"], 2)),
            ],
        )
    ui.print_json(summary)
