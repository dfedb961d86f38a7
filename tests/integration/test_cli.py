"""The command line as a user meets it: every command documents itself with an example."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from pipelines import __version__
from semmap_cli.main import cli


def _commands(group: click.Group, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for name, cmd in group.commands.items():
        path = (*prefix, name)
        out.append(path)
        if isinstance(cmd, click.Group):
            out.extend(_commands(cmd, path))
    return out


@pytest.mark.parametrize("path", _commands(cli), ids=" ".join)
def test_every_command_has_help_with_an_example(path: tuple[str, ...]) -> None:
    result = CliRunner().invoke(cli, [*path, "--help"])
    assert result.exit_code == 0, result.output
    assert "Example" in result.output
    assert "semmap " + path[0] in result.output


def test_version() -> None:
    result = CliRunner().invoke(cli, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output


def test_validate_json_on_a_valid_scan(tiny_scan) -> None:
    import json

    result = CliRunner().invoke(cli, ["validate", str(tiny_scan), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["valid"] is True
    assert report["frames"] == 8 and report["width"] == 64 and report["height"] == 48
