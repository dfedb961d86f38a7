"""The import rules of DESIGN.md (docs/architecture.md), checked on every module's imports.

Imports point inward: cli → runner → stages/eval → io → core (io imports only io, core and errors;
only the CLI imports the runner). Stages meet only through artifacts (their file contracts live in
pipelines/io/tables/), so no stage package imports another; eval never imports the method it judges;
synth shares no code with the methods; core is pure math that imports nothing of ours above it.
Every import counts: absolute or relative, at module level, inside a function or under
`if TYPE_CHECKING:`.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.conftest import ROOT

SOURCE_DIRS = ("pipelines", "eval", "semmap_cli")
STAGE_PACKAGES = frozenset({"floorplan", "detections", "objects", "places", "localize", "poses"})
METHODS = STAGE_PACKAGES | {"runner"}  # method code: the stages and what orchestrates them
ISOLATED = STAGE_PACKAGES | {"synth"}  # packages that meet the others only through artifacts
CORE_MAY_IMPORT = frozenset({"pipelines.core", "pipelines.errors"})
IO_MAY_IMPORT = CORE_MAY_IMPORT | {"pipelines.io", "pipelines"}  # `pipelines`: its __version__

# Violations not fixed yet, as "path:imported.module" with the reason (ideally empty). The engineer who
# removes one deletes its line; test_known_violations_are_current fails on a stale entry.
KNOWN_VIOLATIONS: dict[str, str] = {}


def _sub(package: str | None) -> str | None:
    """`objects` of `pipelines.objects`; None outside pipelines/."""
    return package.split(".", 1)[1] if package and package.startswith("pipelines.") else None


def _eval_rule(src: str, dst: str) -> bool:
    return src == "eval" and _sub(dst) in METHODS | {"synth"}


def _stage_rule(src: str, dst: str) -> bool:
    return _sub(src) in ISOLATED and _sub(dst) in ISOLATED and src != dst


def _synth_rule(src: str, dst: str) -> bool:
    return _sub(src) == "synth" and (_sub(dst) in METHODS or dst in ("eval", "semmap_cli"))


def _core_rule(src: str, dst: str) -> bool:
    return _sub(src) == "core" and dst not in CORE_MAY_IMPORT


def _io_rule(src: str, dst: str) -> bool:
    return _sub(src) == "io" and dst not in IO_MAY_IMPORT


def _inward_rule(src: str, dst: str) -> bool:
    above = {"semmap_cli": {"semmap_cli"}, "pipelines.runner": {"semmap_cli", "pipelines.runner"}}
    return dst in above and src not in above[dst]


# (reason, forbids(importing package, imported package)); an import is reported under the first rule
# that forbids it.
RULES: tuple[tuple[str, Callable[[str, str], bool]], ...] = (
    ("eval imports no method package", _eval_rule),
    ("synth imports no method code", _synth_rule),
    ("no stage package imports another", _stage_rule),
    ("core imports nothing of ours but core and errors", _core_rule),
    ("io imports only io, core and errors", _io_rule),
    ("only the CLI imports the runner, nothing imports the CLI", _inward_rule),
)


def package_of(module: str) -> str | None:
    """The package a module of ours belongs to for the rules (`pipelines.objects`, `eval`, `semmap_cli`,
    `pipelines.errors`), None for a third-party module."""
    parts = module.split(".")
    if parts[0] in ("eval", "semmap_cli"):
        return parts[0]
    if parts[0] == "pipelines":
        return ".".join(parts[:2])
    return None


def module_name(path: Path, root: Path) -> str:
    """The dotted name of the module at `path` (a package's __init__.py is the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, root: Path, known: set[str]) -> Iterator[tuple[int, str]]:
    """(line, imported module) of every import in the file, relative ones resolved. `from a import b`
    imports the module a.b when that is one of the `known` modules, else a."""
    module = module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                full = f"{base}.{alias.name}"
                yield node.lineno, full if full in known else base


def violations(root: Path) -> list[tuple[str, str]]:
    """(key "path:module", message "path:line → module (rule)") of every forbidden import under root."""
    files = [p for d in SOURCE_DIRS if (root / d).is_dir() for p in sorted((root / d).rglob("*.py"))]
    known = {module_name(p, root) for p in files}
    out = []
    for path in files:
        src = package_of(module_name(path, root))
        rel = path.relative_to(root).as_posix()
        for line, target in sorted(set(imports_of(path, root, known))):
            dst = package_of(target)
            if src is None or dst is None:
                continue
            for reason, forbids in RULES:
                if forbids(src, dst):
                    out.append((f"{rel}:{target}", f"{rel}:{line} → {target} ({reason})"))
                    break
    return out


def test_tree_follows_import_rules() -> None:
    found = [message for key, message in violations(ROOT) if key not in KNOWN_VIOLATIONS]
    assert found == [], "\n".join(found)


# pycolmap's first import replaces Python's SIGTERM handler with glog's (a native stack dump instead of
# exit 143); modules import it through pipelines/core/pycolmap_safe.py, which puts the handler back.
PYCOLMAP_IMPORTERS = {"pipelines/core/pycolmap_safe.py"}


def test_pycolmap_is_imported_only_through_pycolmap_safe() -> None:
    files = [p for d in SOURCE_DIRS if (ROOT / d).is_dir() for p in sorted((ROOT / d).rglob("*.py"))]
    known = {module_name(p, ROOT) for p in files}
    direct = [
        f"{p.relative_to(ROOT).as_posix()}:{line}"
        for p in files
        if p.relative_to(ROOT).as_posix() not in PYCOLMAP_IMPORTERS
        for line, target in imports_of(p, ROOT, known)
        if target.split(".")[0] == "pycolmap"
    ]
    assert direct == [], f"import pycolmap from pipelines.core.pycolmap_safe instead: {direct}"


def test_known_violations_are_current() -> None:
    keys = {key for key, _ in violations(ROOT)}
    assert sorted(set(KNOWN_VIOLATIONS) - keys) == [], "fixed: delete these KNOWN_VIOLATIONS entries"


ALLOWED = {  # file → source: a minimal tree of our packages in which every import is allowed
    "pipelines/objects/model.py": "import numpy as np\nfrom pipelines.core import se3\nfrom . import stage\n",
    "pipelines/objects/stage.py": "from pipelines.io.tables import objects\nfrom .boxes import mapper\n",
    "pipelines/objects/boxes/__init__.py": "from ..model import np\n",
    "pipelines/synth/gen.py": "from pipelines.io.detections import write_detections\n",
    "pipelines/core/se3.py": "from pipelines.errors import BadInputError\nimport numpy\n",
    "pipelines/io/artifacts.py": "from pipelines import __version__\nfrom . import tables\n",
    "eval/floorplan.py": "from pipelines.io.tables import floorplan\nfrom eval import report\n",
    "pipelines/runner/stages.py": "from pipelines.objects import stage\nimport eval.floorplan\n",
    "semmap_cli/run_cmd.py": "from pipelines.runner import stages\nfrom . import ui\n",
}


def _tree(root: Path) -> None:
    """Write the ALLOWED tree (with every package's __init__.py) under root."""
    packages = (*ISOLATED, "core", "io", "draw", "runner")
    for package in ("pipelines", *(f"pipelines/{p}" for p in packages), "eval", "semmap_cli"):
        (root / package).mkdir(parents=True, exist_ok=True)
        (root / package / "__init__.py").write_text("")
    for file, source in ALLOWED.items():
        (root / file).parent.mkdir(parents=True, exist_ok=True)
        (root / file).write_text(source)


FORBIDDEN = [  # (file, source, the rule that must catch it)
    ("pipelines/objects/a.py", "from pipelines.detections import b", "no stage package imports another"),
    ("eval/x.py", "import pipelines.objects.schema", "eval imports no method package"),
    ("eval/y.py", "from pipelines import objects", "eval imports no method package"),
    ("pipelines/synth/s.py", "from ..floorplan import y", "synth imports no method code"),
    ("pipelines/objects/boxes/m.py", "from ...places import geometry", "no stage package imports another"),
    ("pipelines/core/c.py", "def f():\n    from pipelines.io import z", "core imports nothing of ours"),
    ("pipelines/io/t.py", "from pipelines.objects.model import read_objects", "io imports only io"),
    ("eval/z.py", "from pipelines.runner import registry", "eval imports no method package"),
    ("pipelines/draw/d.py", "import semmap_cli.ui", "nothing imports the CLI"),
    (
        "pipelines/places/t.py",
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pipelines.localize import m",
        "no stage package imports another",
    ),
]


def test_allowed_imports_pass(tmp_path: Path) -> None:
    _tree(tmp_path)
    assert violations(tmp_path) == []


@pytest.mark.parametrize(("file", "source", "rule"), FORBIDDEN, ids=[f[0] for f in FORBIDDEN])
def test_rules_catch_a_forbidden_import(tmp_path: Path, file: str, source: str, rule: str) -> None:
    """The test of the test: one forbidden import (absolute, relative, inside a function or under
    TYPE_CHECKING) added to a clean tree is reported once, with its file, line and rule."""
    _tree(tmp_path)
    (tmp_path / file).write_text(f'"""A module."""\n\n{source}\n')
    found = violations(tmp_path)
    assert len(found) == 1, found
    line = 3 + source.count("\n")
    assert found[0][1].startswith(f"{file}:{line} → ") and rule in found[0][1], found
