"""PIPELINE.toml: which stages to run and how each is configured (docs/batch.md).

    name = "synth-eval"
    stages = ["floorplan", "eval-floorplan"]

    [floorplan]
    preset = "default"            # a named preset of the stage
    config = "floorplan.toml"     # a TOML file of keys, relative to this file
    set = { max_depth_m = 4.0 }   # single keys, applied last

A section may also hold the stage's own options (e.g. `backend` of objects, `model` of detect).
Everything is resolved and checked when the file is loaded, so a batch fails before any scan starts.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipelines.errors import ConfigError
from pipelines.io.artifacts import fingerprint_config
from pipelines.io.config import resolve_config
from pipelines.io.inputs import in_scan
from pipelines.runner.order import dependency_order, predecessors
from pipelines.runner.registry import STAGES, StageDef

_SECTION_KEYS = ("preset", "config", "set")


@dataclass(frozen=True)
class PlannedStage:
    """A stage as the pipeline runs it: its options and configuration resolved, and the fingerprint of
    its configuration together with that of every stage it follows (what its artifacts depend on)."""

    name: str
    definition: StageDef
    options: dict[str, Any]
    config: dict[str, Any]
    fingerprint: str


@dataclass(frozen=True)
class Pipeline:
    path: Path
    name: str
    stages: tuple[PlannedStage, ...]

    @property
    def names(self) -> frozenset[str]:
        return frozenset(s.name for s in self.stages)

    @property
    def folders(self) -> dict[str, str]:
        """Each artifact kind the pipeline's stages write into OUT, with its folder (kind → folder)."""
        return {
            kind: s.definition.folder
            for s in self.stages
            for kind in s.definition.outputs
            if s.definition.folder is not None and not in_scan(kind)
        }


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file's table; ConfigError naming the file when it is missing or malformed."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(path, "missing") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(path, f"not valid TOML ({exc})") from None


def local_path(value: str, base: Path) -> Path:
    """A path of a pipeline or batch file: ~ and $VARS expanded, relative ones taken from `base`."""
    p = Path(os.path.expandvars(os.path.expanduser(value)))
    return p if p.is_absolute() else base / p


def load_pipeline(path: str | Path) -> Pipeline:
    """Parse, order and resolve PIPELINE.toml; ConfigError names the file and the problem."""
    path = Path(path)
    data = read_toml(path)
    names = data.get("stages")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(path, "`stages` must be a non-empty list of stage names")
    unknown = [n for n in names if n not in STAGES]
    if unknown:
        raise ConfigError(path, f"unknown stage {unknown[0]!r} (valid stages: {', '.join(STAGES)})")
    if len(set(names)) != len(names):
        raise ConfigError(path, "a stage is listed twice in `stages`")
    extra = sorted(set(data) - {"name", "stages", *names})
    if extra:
        raise ConfigError(path, f"unknown key or section {extra[0]!r} (sections are named after `stages`)")
    order = dependency_order(names, STAGES, path)
    resolved = {n: _resolve(path, STAGES[n], data.get(n, {})) for n in order}
    planned = []
    for n in order:
        chain = _ancestors(n, order) | {n}
        fp = fingerprint_config({s: resolved[s] for s in sorted(chain)})
        planned.append(PlannedStage(n, STAGES[n], resolved[n][0], resolved[n][1], fp))
    return Pipeline(path.absolute(), str(data.get("name", path.stem)), tuple(planned))


def _ancestors(name: str, chosen: list[str]) -> set[str]:
    found: set[str] = set()
    todo = [name]
    while todo:
        for p in predecessors(STAGES[todo.pop()], chosen, STAGES) - found:
            found.add(p)
            todo.append(p)
    return found


def _resolve(path: Path, stage: StageDef, section: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The stage's (options, config) from its section of the pipeline file."""
    where = f"[{stage.name}]"
    if not isinstance(section, Mapping):
        raise ConfigError(path, f"{where} must be a table")
    allowed = (*_SECTION_KEYS, *stage.options)
    bad = [k for k in section if k not in allowed]
    if bad:
        raise ConfigError(path, f"{where}: unknown key {bad[0]!r} (valid keys: {', '.join(allowed)})")
    sets = section.get("set", {})
    if not isinstance(sets, Mapping):
        raise ConfigError(path, f"{where}: `set` must be a table of configuration keys")
    try:
        given = {k: v for k, v in section.items() if k in stage.options}
        options = resolve_config(stage.options, values=given, values_source=where)
        for key in stage.required:
            if not options[key]:
                raise ConfigError(path, f"{where}: `{key}` is required ({stage.options[key].doc})")
        for key in stage.paths:
            if options[key]:
                options[key] = str(local_path(options[key], path.parent))
        spec = stage.config(options)
        config_file = local_path(section["config"], path.parent) if "config" in section else None
        preset = section.get("preset", spec.default_preset)
        values = {**sets, **spec.fixed}
        config = resolve_config(
            spec.spec, spec.presets, preset, config_file, values=values, values_source=where
        )
    except ConfigError as exc:
        if exc.path == str(path):
            raise
        source = "" if exc.path in (None, where, "--preset") else f"{exc.path}: "
        raise ConfigError(path, f"{where}: {source}{exc.problem}") from None
    return options, config
