"""`semmap import FORMAT SRC DST`."""

from __future__ import annotations

import math
import time
from pathlib import Path
from types import ModuleType

import click

from pipelines.errors import ConfigError
from pipelines.io.config import resolve_config
from semmap_cli.options import LazyChoice, ReferenceCommand, config_options, force_option, strict_option
from semmap_cli.ui import Ui, command


def _importers() -> dict[str, ModuleType]:
    from pipelines.io.importers import IMPORTERS  # every format's parser (pycolmap, open3d)

    return IMPORTERS


def _formats() -> str:
    """The Formats section of the help: one line per importer."""
    importers = _importers()
    width = max(map(len, importers))
    return "\b\nFormats:\n" + "\n".join(f"  {name:<{width}} {m.SUMMARY}" for name, m in importers.items())


def _pose_sigma(ctx: click.Context, param: click.Parameter, value: str | None) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        t, r = (float(x) for x in value.split(","))
    except ValueError:
        raise click.BadParameter("expected TRANS_M,ROT_DEG, e.g. 0.02,1.0") from None
    if not all(math.isfinite(x) and x >= 0 for x in (t, r)):
        raise click.BadParameter("sigmas must be finite and non-negative")
    return t, r


@click.command(
    "import",
    cls=ReferenceCommand,
    reference=_formats,
    help="""Convert a public dataset (FORMAT: the list below) into a semmap scan folder.

Poses are projected onto SO(3) (the largest correction is reported) and the world is rotated to
z-up (the dataset's gravity vector when it has one, else the dominant floor plane); the rotation
is recorded in scan.json. Format-specific keys (intrinsics, calibration) are set with --config or
--set; `--set help=1` lists them.

\b
Example:
  semmap import 7scenes ../shared/data/7scenes_redkitchen_1000 out/kitchen --link --stride 10
  semmap import redwood ../shared/data/open3d_rgbd_testdata out/o3d --pose-sigma 0.02,1
  semmap import tum-detections ../shared/data/tum_fr3_long_office_yolo out/office_dets \\
      --set rgb_list=rgb_full_demo.txt --rgb-dir ../shared/data/tum_fr3_long_office_rgb17 --link
""",
)
@click.argument("fmt", metavar="FORMAT", type=LazyChoice(_importers))
@click.argument("src", type=click.Path(path_type=Path))
@click.argument("dst", type=click.Path(path_type=Path))
@click.option(
    "--stride", type=click.IntRange(min=1), default=1, show_default=True, help="Keep every N-th frame."
)
@click.option("--max-frames", type=click.IntRange(min=1), default=None, help="Stop after N frames.")
@click.option(
    "--link", is_flag=True, help="Symlink source images that need no conversion instead of copying."
)
@click.option(
    "--rgb-dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Detection-only formats (tum-detections): folder of the colour images that exist; "
    "frames whose image is there get it, the others have none.",
)
@click.option(
    "--pose-sigma",
    callback=_pose_sigma,
    metavar="TRANS_M,ROT_DEG",
    help="Attach an isotropic pose covariance where the dataset has none.",
)
@config_options
@strict_option
@force_option("DST")
@command
def import_scan(
    fmt: str,
    src: Path,
    dst: Path,
    stride: int,
    max_frames: int | None,
    link: bool,
    rgb_dir: Path | None,
    pose_sigma: tuple[float, float] | None,
    config_file: Path | None,
    overrides: tuple[str, ...],
    strict: bool,
    force: bool,
    ui: Ui,
) -> None:
    from pipelines.io.importers import import_stage
    from pipelines.io.importers.common import ImportOptions
    from pipelines.io.scan_format import SCAN_JSON, ScanMeta

    module = _importers()[fmt]
    if any(o.split("=", 1)[0] == "help" for o in overrides):
        for key, p in module.CONFIG.items():
            click.echo(f"{key} = {p.default!r}  # {p.doc}")
        return
    config = resolve_config(module.CONFIG, config_file=config_file, overrides=overrides)
    if rgb_dir is not None:
        if "rgb_dir" not in module.CONFIG:
            raise ConfigError("--rgb-dir", f"only for detection-only formats, not {fmt}")
        config["rgb_dir"] = str(rgb_dir)
    if not src.exists():
        raise ConfigError(src, "source folder does not exist")
    t0 = time.perf_counter()
    inputs = import_stage.Inputs(src, fmt, ImportOptions(stride, max_frames, link, pose_sigma))
    counts = import_stage.run(inputs, dst, config, ui.progress(), strict=strict, force=force).counts
    elapsed = time.perf_counter() - t0
    camera = ScanMeta.load(dst / SCAN_JSON).camera
    ui.table(
        f"imported {fmt} → {dst}",
        [
            ("frames", counts["frames"]),
            ("skipped frames", counts["skipped"]),
            *([("detections", counts["detections"])] if counts["detections"] is not None else []),
            ("resolution", f"{camera.width}×{camera.height}"),
            ("z-up from", counts["up_method"]),
            ("largest SO(3) correction", counts["so3_max_correction"]),
            ("time (s)", round(elapsed, 2)),
        ],
    )
    ui.print_json({"format": fmt, "dst": str(dst), **counts, "time_s": elapsed})
