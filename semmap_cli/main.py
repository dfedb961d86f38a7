"""The `semmap` command group."""

from __future__ import annotations

import click

from pipelines import __version__
from semmap_cli.batch_cmd import batch
from semmap_cli.detect_cmd import detect
from semmap_cli.eval_cmd import eval_group
from semmap_cli.floorplan_cmd import floorplan
from semmap_cli.import_cmd import import_scan
from semmap_cli.localize_cmd import localize
from semmap_cli.objects_cmd import objects
from semmap_cli.places_cmd import places_group
from semmap_cli.refine_cmd import refine_detections
from semmap_cli.refine_poses_cmd import refine_poses
from semmap_cli.report_cmd import report
from semmap_cli.run_cmd import run
from semmap_cli.synth_cmd import synth
from semmap_cli.validate_cmd import validate


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="semmap")
def cli() -> None:
    """semmap: indoor RGB-D scans to semantic maps, and how good they are.

    Every command's --help has examples; they run as shown from the repository root, on the committed
    example scan example_data/home3 (docs/cli.md).

    \b
    Example:
      semmap validate example_data/home3
      semmap floorplan example_data/home3 out/home3
      semmap eval floorplan out/home3 example_data/home3
    """


cli.add_command(validate)
cli.add_command(import_scan)
cli.add_command(synth)
cli.add_command(floorplan)
cli.add_command(detect)
cli.add_command(eval_group)
cli.add_command(refine_detections)
cli.add_command(objects)
cli.add_command(refine_poses)
cli.add_command(localize)
cli.add_command(places_group)
cli.add_command(run)
cli.add_command(batch)
cli.add_command(report)


def main() -> None:
    cli(prog_name="semmap")
