"""PIPELINE.toml: which stages to run and how each is configured (docs/batch.md).

    name = "synth-eval"
    stages = ["floorplan", "objects", "objects-voxels", "eval-objects-voxels"]

    [floorplan]
    preset = "default"            # a named preset of the stage
    config = "floorplan.toml"     # a TOML file of keys, relative to this file
    set = { max_depth_m = 4.0 }   # single keys, applied last

    [objects-voxels]              # a further entry of a stage: `stage` names it
    stage = "objects"             # it writes OUT/objects-voxels/objects/
    backend = "voxels"

    [eval-objects-voxels]
    stage = "eval-objects"        # its report goes to OUT/eval/objects-voxels/
    objects = "objects-voxels"    # an input kind → the entry it is read from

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
from pipelines.io.stage import Progress
from pipelines.io.tables.reports import EVAL_DIR
from pipelines.runner.context import RunContext
from pipelines.runner.order import Entry, dependency_order, predecessors, resolve_sources
from pipelines.runner.registry import STAGES, StageDef

_SECTION_KEYS = ("preset", "config", "set", "stage")
# OUT's folders of the stages: a further entry's name (its own OUT/<name>/) must not be one of them
_RESERVED = {EVAL_DIR, *(s.folder.split("/")[0] for s in STAGES.values() if s.folder)}


@dataclass(frozen=True)
class PlannedStage:
    """An entry as the pipeline runs it: its options and configuration resolved, the fingerprint of its
    configuration together with that of every entry it follows (what its artifacts depend on), what it
    reads (`sources`: kind → entry; `scan` → None for SOURCE), and where it writes, relative to OUT
    (`root`: "" or its own folder for a further entry of a stage; `folder`: its outputs, None when it
    writes into the working scan)."""

    name: str
    definition: StageDef
    options: dict[str, Any]
    config: dict[str, Any]
    fingerprint: str
    sources: Mapping[str, str | None]
    root: str
    folder: str | None


@dataclass(frozen=True)
class Pipeline:
    path: Path
    name: str
    stages: tuple[PlannedStage, ...]

    def context(
        self, stage: PlannedStage, source: Path, out: Path, progress: Progress, force: bool, strict: bool
    ) -> RunContext:
        """What `stage`'s adapter gets on one scan: its inputs as paths under OUT (SOURCE for the scan
        when no entry before it writes one)."""
        by_name = {s.name: s for s in self.stages}

        def where(entry: str | None) -> Path:
            return source if entry is None else out / str(by_name[entry].folder)

        inputs = {kind: where(entry) for kind, entry in stage.sources.items()}
        folder = None if stage.folder is None else out / stage.folder
        return RunContext(source, out, out / stage.root, folder, inputs, progress, force, strict)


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
    if len(set(names)) != len(names):
        raise ConfigError(path, "a stage is listed twice in `stages`")
    extra = sorted(set(data) - {"name", "stages", *names})
    if extra:
        raise ConfigError(path, f"unknown key or section {extra[0]!r} (sections are named after `stages`)")
    sections = {n: data.get(n, {}) for n in names}
    entries = [_entry(path, n, sections[n], names) for n in names]
    order = dependency_order(entries, path)
    resolved = {e.name: _resolve(path, e, sections[e.name]) for e in order}
    sources = resolve_sources(order)
    planned = []
    for e in order:
        chain = _ancestors(e, order) | {e.name}
        fp = fingerprint_config({s: resolved[s] for s in sorted(chain)})
        root, folder = _place(e)
        planned.append(PlannedStage(e.name, e.stage, *resolved[e.name], fp, sources[e.name], root, folder))
    return Pipeline(path.absolute(), str(data.get("name", path.stem)), tuple(planned))


def _entry(path: Path, name: str, section: Any, names: list[str]) -> Entry:
    """The entry `name` of `stages`: its stage (`stage = …` of its section, else its name) and the entries
    its section names for input kinds."""
    where = f"[{name}]"
    if not isinstance(section, Mapping):
        raise ConfigError(path, f"{where} must be a table")
    stage = section.get("stage", name)
    if stage not in STAGES:
        what = f"stage {stage!r}" if "stage" in section else f"stage {name!r}"
        raise ConfigError(path, f"unknown {what} (valid stages: {', '.join(STAGES)})")
    if name != stage and (name in STAGES or name in _RESERVED):
        raise ConfigError(
            path, f"{where}: a further entry of {stage!r} needs a name of its own, not {name!r}"
        )
    definition = STAGES[stage]
    picks = {k: section[k] for k in definition.pickable if k in section}
    for kind, other in picks.items():
        if other not in names or other == name:
            raise ConfigError(path, f"{where}: `{kind}` must name another entry of `stages`, not {other!r}")
    return Entry(name, definition, picks)


def _place(entry: Entry) -> tuple[str, str | None]:
    """(root, folder) of an entry under OUT: a stage's first entry writes OUT/<its folder>; a further
    one its own OUT/<entry>/<folder> (an evaluation OUT/eval/<entry without eval->/)."""
    folder = entry.stage.folder
    if entry.name == entry.stage.name or folder is None:
        return "", folder
    if entry.stage.report:
        return "", f"{EVAL_DIR}/{entry.name.removeprefix('eval-')}"
    return entry.name, f"{entry.name}/{folder}"


def _ancestors(entry: Entry, order: list[Entry]) -> set[str]:
    by_name = {e.name: e for e in order}
    found: set[str] = set()
    todo = [entry]
    while todo:
        for p in predecessors(todo.pop(), order) - found:
            found.add(p)
            todo.append(by_name[p])
    return found


def _resolve(path: Path, entry: Entry, section: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The entry's (options, config) from its section of the pipeline file."""
    where, stage = f"[{entry.name}]", entry.stage
    allowed = (*_SECTION_KEYS, *stage.options, *stage.pickable)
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
