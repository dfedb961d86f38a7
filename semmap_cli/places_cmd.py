"""The `semmap places` group: categorize (`semmap places MAP OUT`), plan-views and simulate."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import resolve_config
from semmap_cli.options import (
    LazyChoice,
    ReferenceCommand,
    config_options,
    force_option,
    preset_option,
    presets_and_keys,
)
from semmap_cli.places_simulate_cmd import simulate as places_simulate
from semmap_cli.ui import Ui, command


def _presets() -> list[str]:
    from pipelines.places import PRESETS  # the knowledge bases and the planner (numpy, scipy)

    return list(PRESETS)


def _policies() -> tuple[str, ...]:
    from pipelines.places.planner import POLICIES

    return POLICIES


def _reference() -> str:
    from pipelines.places import CONFIG, PRESETS

    return presets_and_keys(PRESETS, CONFIG, "docs/places.md")


class _DefaultGroup(click.Group):
    """A group whose first argument, when it names no subcommand, goes to the `categorize` command."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ("-h", "--help"):
            args = ["categorize", *args]
        return super().parse_args(ctx, args)


@click.group(
    "places",
    cls=_DefaultGroup,
    help="""Place categorization from mapped objects, and active pan planning.

\b
  semmap places MAP OUT            categorize the places of MAP (same as `places categorize`)
  semmap places plan-views MAP …   plan where a pan camera looks along a path
  semmap places simulate SCAN OUT  each pan policy simulated through a synthetic scan

\b
Example:
  semmap floorplan example_data/home3 out/home3
  semmap objects example_data/home3 out/home3
  semmap places out/home3 out/home3
  semmap places plan-views out/home3 --path example_data/home3/gt/trajectory.parquet --policy mdp
""",
)
def places_group() -> None:
    pass


places_group.add_command(places_simulate)


@places_group.command(
    "categorize",
    cls=ReferenceCommand,
    reference=_reference,
    help="""Categorize each place of MAP from the objects mapped inside it, into OUT/places/.

MAP is an output folder with objects/ (semmap objects) and, optionally, floorplan/ (its rooms are the
places). --places FILE.json gives the polygons instead; with neither, the whole map is one place.
Writes places.parquet (category distribution and entropy per place) and floorplan.svg/.png (each
room named by its category, with a legend).

\b
Example:
  semmap floorplan example_data/home3 out/home3
  semmap objects example_data/home3 out/home3
  semmap places out/home3 out/home3
  semmap places out/home3 out/home3-open --preset open-vocabulary --json
""",
)
@click.argument("map_dir", metavar="MAP", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@click.option("--places", "places_file", type=click.Path(path_type=Path), help="JSON file of place polygons.")
@preset_option(_presets)
@config_options
@force_option("OUT/places")
@command
def categorize(
    map_dir: Path,
    out: Path,
    places_file: Path | None,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    ui: Ui,
) -> None:
    from pipelines.places import CONFIG, PRESETS, Inputs, run

    config = resolve_config(CONFIG, PRESETS, preset, config_file, overrides)
    result = run(Inputs.of_map(map_dir, places_file), out, config, ui.progress(), force=force)
    c = result.counts
    rows = [("places", f"{c.get('places')} (from {c.get('places_source')})"), ("objects", c.get("objects"))]
    rows += [(f"place {pid}", cat) for pid, cat in (c.get("categories") or {}).items()]
    rows.append(("time (s)", result.timings_s.get("total")))
    ui.stage_summary(f"places of {map_dir}", result, rows)


@places_group.command(
    "plan-views",
    help="""Plan the pan angle of a camera at every step of a robot path.

PATH.parquet: columns t, x, y, yaw (or timestamp, T_world_cam: resampled every step_s). MAP gives the
places (floorplan/ rooms or --places FILE.json), the walls that block the view, and, when
MAP/places/places.parquet exists, what is already known of each place. Policies: mdp (next best view,
finite-horizon dynamic programming, replanned each step), fixed, rotating, explore. Writes VIEWS.parquet
(step, t, x, y, yaw, pan, pan_deg, place, gain).

\b
Example:
  semmap floorplan example_data/home3 out/home3
  semmap places plan-views out/home3 --path example_data/home3/gt/trajectory.parquet \\
      --policy mdp --horizon 10 --out out/home3/views.parquet
""",
)
@click.argument("map_dir", metavar="MAP", type=click.Path(path_type=Path))
@click.option("--path", "path_file", required=True, type=click.Path(path_type=Path), help="Robot path table.")
@click.option("--policy", type=LazyChoice(_policies), default="mdp", show_default=True, help="Pan policy.")
@click.option("--places", "places_file", type=click.Path(path_type=Path), help="JSON file of place polygons.")
@click.option("--fov-deg", type=float, default=None, help="Horizontal field of view (default: fov_deg).")
@click.option("--pan-range-deg", type=float, default=None, help="Total pan range (default: pan_range_deg).")
@click.option("--pan-speed-deg-s", type=float, default=None, help="Pan speed (default: pan_speed_deg_s).")
@click.option("--horizon", type=int, default=None, help="MDP look-ahead in steps (default: horizon).")
@click.option(
    "--out", "out_file", type=click.Path(path_type=Path), help="Views table [MAP/views_POLICY.parquet]."
)
@config_options
@force_option("the plan_views/ folder beside the views table")
@command
def plan_views_cmd(
    map_dir: Path,
    path_file: Path,
    policy: str,
    places_file: Path | None,
    fov_deg: float | None,
    pan_range_deg: float | None,
    pan_speed_deg_s: float | None,
    horizon: int | None,
    out_file: Path | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    ui: Ui,
) -> None:
    from pipelines.io.tables.places import views
    from pipelines.places import CONFIG
    from pipelines.places.plan_views_stage import Inputs, export_views, run

    flags = {
        "policy": policy,
        "fov_deg": fov_deg,
        "pan_range_deg": pan_range_deg,
        "pan_speed_deg_s": pan_speed_deg_s,
        "horizon": horizon,
    }
    config = resolve_config(CONFIG, config_file=config_file, overrides=overrides, values=flags)
    out_file = out_file or views(policy).path(map_dir)
    # the stage folder (its manifest: a rerun with the same inputs is skipped) goes beside the table
    inputs = Inputs.of_map(map_dir, path_file, places_file)
    result = run(inputs, out_file.parent, config, ui.progress(), force=force)
    export_views(result.out_dir, policy, out_file)
    c, skipped = result.counts, result.skipped
    summary = {"out": str(out_file), **c, "time_s": result.timings_s["total"], "skipped": skipped}
    ui.table(
        f"{policy} pan schedule → {out_file}{' (up to date, skipped)' if skipped else ''}",
        [(k, summary[k]) for k in ("steps", "places", "mean_abs_pan_deg", "plan_ms_per_step", "time_s")],
    )
    ui.print_json(summary)
