"""`semmap localize build-map SCAN MAP` and `semmap localize query MAP QUERIES OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from pipelines.io.config import describe, resolve_config
from pipelines.io.scan_reader import Scan
from pipelines.localize import build, query
from pipelines.localize.config import (
    BUILD_CONFIG,
    BUILD_PRESETS,
    DETECTORS,
    MATCHERS,
    QUERY_CONFIG,
    QUERY_PRESETS,
)
from semmap_cli.options import config_options, strict_option
from semmap_cli.ui import Ui, command


@click.group("localize")
def localize() -> None:
    """Visual localization against a semmap map, across keypoint detectors (CoplaMatch).

    \b
    Example:
      semmap localize build-map out/kitchen out/kitchen --set frame_stride=20
      semmap localize query out/kitchen out/kitchen out/kq --detector orb --matcher coplamatch \\
          --set frame_stride=20 --set frame_offset=10
      semmap eval localize out/kq out/kitchen --json
    """


def _common(presets: dict) -> click.decorators.FC:
    def decorate(fn):
        fn = strict_option(fn)
        fn = click.option("--force", is_flag=True, help="Redo even when the output is up to date.")(fn)
        fn = config_options(fn)
        return click.option(
            "--preset", type=click.Choice(sorted(presets)), default=None, help="Named configuration preset."
        )(fn)

    return decorate


@localize.command(
    "build-map",
    help=f"""Build a localization map of SCAN into MAP/localize_map/: keyframes, keypoints and
descriptors, 3D points from depth (triangulated between keyframes through pycolmap when the scan
has no depth), a plane per point (MAP/floorplan/ walls when `semmap floorplan SCAN MAP` ran, else
Open3D plane segmentation), VLAD vectors (also from ORB, AKAZE and BRISK keypoints, for their
queries), and a COLMAP export.

\b
Presets: {", ".join(BUILD_PRESETS)}. Keys (--set key=value; see docs/localize.md):
{describe(BUILD_CONFIG)}

\b
Example:
  semmap localize build-map out/kitchen out/kitchen --detector sift --set frame_stride=20
""",
)
@click.argument("scan", type=click.Path(path_type=Path))
@click.argument("map_root", metavar="MAP", type=click.Path(path_type=Path))
@click.option(
    "--detector", type=click.Choice(DETECTORS), default=None, help="Keypoint detector (default sift)."
)
@_common(BUILD_PRESETS)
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
    sets = [*overrides, *([f'detector="{detector}"'] if detector else [])]
    config = resolve_config(BUILD_CONFIG, BUILD_PRESETS, preset, config_file, sets)
    opened = Scan.open(scan)
    result = build.run(opened, map_root, config, ui.progress(), strict=strict, force=force)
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

\b
Presets: {", ".join(QUERY_PRESETS)}. Keys (--set key=value; see docs/localize.md):
{describe(QUERY_CONFIG)}

\b
Example:
  semmap localize query out/kitchen out/kitchen out/kq --detector orb --matcher coplamatch \\
      --set frame_stride=20 --set frame_offset=10
  semmap eval localize out/kq out/kitchen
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
@_common(QUERY_PRESETS)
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
    sets = list(overrides)
    sets += [f'detector="{detector}"'] if detector else []
    sets += [f'matcher="{matcher}"'] if matcher else []
    sets += ["adapt_keypoints=true"] if adapt_keypoints else []
    config = resolve_config(QUERY_CONFIG, QUERY_PRESETS, preset, config_file, sets)
    result = query.run(map_root, Scan.open(queries), out, config, ui.progress(), strict=strict, force=force)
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
