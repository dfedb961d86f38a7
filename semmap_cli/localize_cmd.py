"""`semmap localize build-map SCAN MAP` and `semmap localize query MAP QUERIES OUT`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click

from pipelines.io.config import resolve_config
from pipelines.io.tables.floorplan import STAGE_DIR as FLOORPLAN_DIR
from pipelines.localize.localize_config import (
    BUILD_CONFIG,
    BUILD_PRESETS,
    DETECTORS,
    MATCHERS,
    QUERY_CONFIG,
    QUERY_PRESETS,
)
from semmap_cli.options import F, config_options, force_option, preset_option, presets_and_keys, strict_option
from semmap_cli.ui import Ui, command


@click.group("localize")
def localize() -> None:
    """Visual localization against a semmap map, across keypoint detectors (CoplaMatch).

    \b
    Example:
      semmap localize build-map example_data/home3 out/home3-map --set frame_stride=8
      semmap localize query out/home3-map example_data/home3 out/home3-orb --detector orb \\
          --set frame_stride=16 --set frame_offset=4
      semmap eval localize out/home3-orb example_data/home3 --json
    """


def _common(presets: dict, out: str) -> Callable[[F], F]:
    """--preset, --config/--set, --force (for `out`) and --strict, as every localize command has them."""

    def decorate(fn: F) -> F:
        fn = strict_option(fn)
        fn = force_option(out)(fn)
        fn = config_options(fn)
        return preset_option(presets)(fn)

    return decorate


@localize.command(
    "build-map",
    help=f"""Build a localization map of SCAN into MAP/localize_map/: keyframes, keypoints and
descriptors, 3D points from depth (triangulated between keyframes through pycolmap when the scan
has no depth), a plane per point (MAP/floorplan/ walls when `semmap floorplan SCAN MAP` ran, else
Open3D plane segmentation), VLAD vectors (also from ORB, AKAZE and BRISK keypoints, for their
queries), and a COLMAP export.

{presets_and_keys(BUILD_PRESETS, BUILD_CONFIG, "docs/localize.md")}

\b
Example:
  semmap localize build-map example_data/home3 out/home3-map --detector sift --set frame_stride=8
  semmap floorplan example_data/home3 out/home3
  semmap localize build-map example_data/home3 out/home3 --set frame_stride=8
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("map_root", metavar="MAP", type=click.Path(path_type=Path))
@click.option(
    "--detector", type=click.Choice(DETECTORS), default=None, help="Keypoint detector (default sift)."
)
@_common(BUILD_PRESETS, "MAP/localize_map")
@command
def build_map(
    scan: Path,
    map_root: Path,
    detector: str | None,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.io.scan_reader import Scan
    from pipelines.localize import build_map_stage  # OpenCV, Open3D and pycolmap load only when it runs

    flags = {"detector": detector}
    config = resolve_config(BUILD_CONFIG, BUILD_PRESETS, preset, config_file, overrides, values=flags)
    opened = Scan.open(scan)
    walls = map_root / FLOORPLAN_DIR  # MAP/floorplan/ of `semmap floorplan SCAN MAP`, when it ran
    inputs = build_map_stage.Inputs(opened, walls if walls.is_dir() else None)
    result = build_map_stage.run(inputs, map_root, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"localization map of {opened.meta.name}",
        result,
        [
            ("keyframes", f"{c.get('keyframes')} ({c.get('skipped_frames', 0)} skipped)"),
            ("detector / descriptor", f"{c.get('detector')} / {c.get('descriptor')}"),
            ("map points", f"{c.get('points')} ({c.get('points_source')})"),
            ("points on planes", c.get("points_on_planes")),
            ("planes (floor-plan walls)", f"{c.get('planes')} ({c.get('wall_planes')})"),
            ("time (s)", t.get("total")),
        ],
    )


@localize.command(
    "query",
    help=f"""Localize the images of the scan QUERIES against MAP (a build-map output); results into
OUT/localize/poses.parquet: localized or not (with the reason), pose, inliers, times.

Query keypoints come from --detector with the scale and orientation it gives them, described with the
map's descriptor; --adapt-keypoints re-estimates them the SIFT way (an upper bound). With
coplamatch, queries with depth images also get their planes segmented from it (query_planes). The
queries' own poses are never read (they are ground truth for `semmap eval localize`).

{presets_and_keys(QUERY_PRESETS, QUERY_CONFIG, "docs/localize.md")}

\b
Example:
  semmap localize build-map example_data/home3 out/home3-map --set frame_stride=8
  semmap localize query out/home3-map example_data/home3 out/home3-orb --detector orb --matcher coplamatch \\
      --set frame_stride=16 --set frame_offset=4
  semmap eval localize out/home3-orb example_data/home3
""",
)
@click.argument("map_root", metavar="MAP", type=click.Path(path_type=Path))
@click.argument("queries", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--detector", type=click.Choice(DETECTORS), default=None, help="Query keypoint detector (default sift)."
)
@click.option(
    "--matcher", type=click.Choice(MATCHERS), default=None, help="2D–3D matcher (default coplamatch)."
)
@click.option("--adapt-keypoints", is_flag=True, help="Rescale and re-orient query keypoints the SIFT way.")
@_common(QUERY_PRESETS, "OUT/localize")
@command
def query_cmd(
    map_root: Path,
    queries: Path,
    out: Path,
    detector: str | None,
    matcher: str | None,
    adapt_keypoints: bool,
    preset: str | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    force: bool,
    strict: bool,
    ui: Ui,
) -> None:
    from pipelines.io.scan_reader import Scan
    from pipelines.localize import query_stage  # OpenCV and pycolmap load only when it runs

    flags = {"detector": detector, "matcher": matcher, "adapt_keypoints": adapt_keypoints or None}
    config = resolve_config(QUERY_CONFIG, QUERY_PRESETS, preset, config_file, overrides, values=flags)
    inputs = query_stage.Inputs(map_root, Scan.open(queries))
    result = query_stage.run(inputs, out, config, ui.progress(), strict=strict, force=force)
    c, t = result.counts, result.timings_s
    ui.stage_summary(
        f"localization of {queries}",
        result,
        [
            ("queries", f"{c.get('queries')} ({c.get('skipped_frames', 0)} skipped)"),
            ("localized", c.get("localized")),
            ("detector → descriptor", f"{c.get('detector')} → {c.get('descriptor')}"
             + (" (adapted)" if c.get("adapt_keypoints") else "")),
            ("matcher", c.get("matcher")),
            ("median time per query (s)", c.get("median_time_s")),
            ("time (s)", t.get("total")),
        ],
    )  # fmt: skip
