"""Every example a command's --help shows runs as shown: each command's `Example:` block (the whole tree,
groups included) runs from a fresh folder holding a copy of example_data/, in order (a block's later lines
may read what its earlier ones wrote), and every line exits 0. Paths under ../shared/data point at the
real-data folder; blocks that use it are real_data tests (skipped when it is missing). A line piped into
`jq` must print JSON."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from semmap_cli.main import cli
from tests.conftest import ROOT, data_dir

SHARED = "../shared/data"


def commands(group: click.Group, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """The path of every command under `group` (itself first), depth first."""
    out = [prefix]
    for name, cmd in sorted(group.commands.items()):
        if isinstance(cmd, click.Group):
            out.extend(commands(cmd, (*prefix, name)))
        else:
            out.append((*prefix, name))
    return out


def examples(path: tuple[str, ...]) -> list[str]:
    """The lines of the `Example:` block of `semmap PATH --help`, `\\` continuations joined."""
    text = CliRunner().invoke(cli, [*path, "--help"], terminal_width=200).output
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "Example:") + 1
    indent = len(lines[start]) - len(lines[start].lstrip())
    block: list[str] = []
    for line in lines[start:]:
        if not line.strip() or len(line) - len(line.lstrip()) < indent:
            break
        if block and block[-1].endswith("\\"):
            block[-1] = block[-1][:-1].rstrip() + " " + line.strip()
        else:
            block.append(line.strip())
    return block


def _case(path: tuple[str, ...]) -> pytest.param:
    lines = examples(path)
    marks = [pytest.mark.real_data] if any(SHARED in line for line in lines) else []
    return pytest.param(lines, id=" ".join(("semmap", *path)), marks=marks)


@pytest.mark.parametrize("lines", [_case(p) for p in commands(cli)])
def test_help_example_runs(lines: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert lines, "the help has an empty Example: block"
    shutil.copytree(ROOT / "example_data", tmp_path / "example_data", symlinks=True)
    monkeypatch.chdir(tmp_path)
    for line in lines:
        command, _, pipe = line.partition(" | ")
        argv = [a.replace(SHARED, str(data_dir())) for a in shlex.split(command)]
        assert argv[0] == "semmap", line
        result = CliRunner().invoke(cli, argv[1:])
        assert result.exit_code == 0, f"{line}\n{result.output}"
        if pipe.startswith("jq"):
            json.loads(result.stdout)
