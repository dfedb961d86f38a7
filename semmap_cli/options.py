"""Options several commands share, declared once so their names and help read the same everywhere.

Command modules are imported by `semmap --help`, `--version` and every command, so they import only
click and light modules (configuration specs and presets); what lives in slow modules (stage code,
registries that import every stage or dataset format) is reached through `LazyChoice` and
`ReferenceCommand`, loaded only when the option is parsed or the command's own --help is shown.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import cached_property
from pathlib import Path
from typing import Any

import click

from pipelines.io.config import ConfigSpec, describe

F = Callable[..., Any]

FORCE_HELP = "Redo and replace {out} even when it exists or is up to date."


def config_options(fn: F) -> F:
    """--config FILE.toml and --set KEY=VALUE (see docs/configuration.md)."""
    fn = click.option(
        "--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override one configuration key."
    )(fn)
    return click.option(
        "--config", "config_file", type=click.Path(path_type=Path), help="TOML file of configuration keys."
    )(fn)


strict_option = click.option(
    "--strict", is_flag=True, help="Fail on the first broken frame instead of skipping it."
)


detections_option = click.option(
    "--detections",
    type=click.Path(path_type=Path),
    default=None,
    help="Detections of an upstream stage: OUT/detections of refine-detections (or that OUT). "
    "Default: the scan's own detections.parquet.",
)


def force_option(out: str) -> Callable[[F], F]:
    """--force, one meaning everywhere: do the work and replace `out` even when it exists (without
    --force a stage skips an up-to-date output, and import, synth and refine-poses refuse an existing DST)."""
    return click.option("--force", is_flag=True, help=FORCE_HELP.format(out=out))


def preset_option(presets: Iterable[str] | Callable[[], Iterable[str]]) -> Callable[[F], F]:
    """--preset NAME, choices given or loaded lazily (a callable)."""
    choice = LazyChoice(presets) if callable(presets) else click.Choice(sorted(presets))
    return click.option("--preset", type=choice, default=None, help="Named configuration preset.")


def stage_options(presets: Iterable[str] | Callable[[], Iterable[str]], stage_dir: str) -> Callable[[F], F]:
    """SCAN OUT, --preset, --config/--set, --force and --strict: the shape of every mapping stage command."""

    def decorate(fn: F) -> F:
        fn = strict_option(fn)
        fn = force_option(f"OUT/{stage_dir}")(fn)
        fn = config_options(fn)
        fn = preset_option(presets)(fn)
        fn = click.argument("out", type=click.Path(path_type=Path))(fn)
        return click.argument("scan", type=click.Path(path_type=Path))(fn)

    return decorate


class LazyChoice(click.Choice):
    """A click.Choice whose choices come from `load()` the first time they are needed (parsing the
    option, its command's --help, completion): for registries that import what they register."""

    def __init__(self, load: Callable[[], Iterable[str]], case_sensitive: bool = True) -> None:
        self._load = load
        self.case_sensitive = case_sensitive

    @cached_property
    def choices(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(self._load())


def presets_and_keys(presets: Iterable[str], spec: ConfigSpec, doc: str) -> str:
    """The reference section of a stage's help: its presets and configuration keys (see `doc`)."""
    return f"\b\nPresets: {', '.join(presets)}. Keys (--set key=value; see {doc}):\n{describe(spec)}"


class ReferenceCommand(click.Command):
    """A command whose --help ends with a reference section (presets, configuration keys, formats)
    that `reference()` builds only when that help is shown, from modules slow to import."""

    def __init__(self, *args: Any, reference: Callable[[], str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.reference = reference

    def format_epilog(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        formatter.write_paragraph()
        with formatter.indentation():
            formatter.write_text(self.reference())
