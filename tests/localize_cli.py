"""`semmap localize` through the CLI for tests: one command's --json output, and a query run with its
evaluation."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from semmap_cli.main import cli


def cli_json(*args: str | Path) -> dict:
    """Run `semmap ARGS --json`, assert exit 0, return the parsed output."""
    r = CliRunner().invoke(cli, [str(a) for a in args] + ["--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def query_and_evaluate(map_root: Path, queries: Path, out: Path, *options: str) -> dict:
    """`semmap localize query MAP QUERIES OUT OPTIONS`, then `semmap eval localize OUT QUERIES`'s report."""
    cli_json("localize", "query", map_root, queries, out, *options)
    return cli_json("eval", "localize", out, queries)
