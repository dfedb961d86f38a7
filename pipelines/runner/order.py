"""The order a pipeline's entries run in and what each reads, derived from what their stages declare they
read and write (registry.py): an entry runs after every other entry writing a kind it reads (its
fallback kind when none writes the kind itself), or after the one entry its section names for that kind
(`objects = "objects-voxels"`; a further entry of a stage is read only where it is picked or the only
producer); ties in registry order, then in the order `stages` lists them.

Kinds of the scan (`scan`, `scan.detections`) need no producer: the scan given may hold them. Any other
kind an entry requires must have a producer in the pipeline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.errors import ConfigError
from pipelines.io.inputs import SCAN, Input, in_scan
from pipelines.runner.registry import STAGES, StageDef


@dataclass(frozen=True)
class Entry:
    """One entry of a pipeline: its name (the section), its stage, and the entries its section names for
    input kinds (`picks`: kind → entry)."""

    name: str
    stage: StageDef
    picks: Mapping[str, str] = field(default_factory=dict)


def producers(kind: str, entries: Sequence[Entry]) -> list[str]:
    """The entries that write `kind`, in the given order."""
    return [e.name for e in entries if kind in e.stage.outputs]


def source_entries(entry: Entry, inp: Input, entries: Sequence[Entry]) -> list[str]:
    """The entries `entry` may read `inp` from: the one it picks, else the producers of its kind, else of
    its fallback kind. A further entry of a stage (`objects-voxels`) is read only where a section picks
    it, or where it is the only producer."""
    if inp.kind in entry.picks:
        return [entry.picks[inp.kind]]
    for kind in (inp.kind, inp.fallback):
        found = (
            [] if kind is None else [e for e in entries if kind in e.stage.outputs and e.name != entry.name]
        )
        first = [e for e in found if e.name == e.stage.name]
        if found:
            return [e.name for e in first or found]
    return []


def predecessors(entry: Entry, entries: Sequence[Entry]) -> set[str]:
    """The entries that must run before `entry`."""
    return {n for inp in entry.stage.inputs for n in source_entries(entry, inp, entries)}


def missing_input(entry: Entry, entries: Sequence[Entry]) -> str | None:
    """The problem of the first required input that no entry writes (and the scan cannot hold), or None."""
    for inp in entry.stage.inputs:
        if inp.optional or in_scan(inp.kind) or source_entries(entry, inp, entries):
            continue
        writers = " or ".join(repr(s.name) for s in STAGES.values() if inp.kind in s.outputs)
        return f"stage {entry.name!r} needs {writers} in `stages` (it reads {inp.kind})"
    return None


def dependency_order(entries: Sequence[Entry], source: Path) -> list[Entry]:
    """`entries` sorted so that every entry follows its predecessors (Kahn's algorithm, taking the ready
    entry first in registry order, then in listing order). ConfigError (naming `source`) for a missing
    required input or a cycle."""
    for entry in entries:
        problem = missing_input(entry, entries)
        if problem:
            raise ConfigError(source, problem)
    registry = list(STAGES)
    rank = {e.name: (registry.index(e.stage.name), i) for i, e in enumerate(entries)}
    by_name = {e.name: e for e in entries}
    waiting = {e.name: predecessors(e, entries) for e in entries}
    order: list[Entry] = []
    while waiting:
        ready = [n for n, before in waiting.items() if not before]
        if not ready:
            raise ConfigError(source, f"stages {', '.join(sorted(waiting))} depend on each other")
        first = min(ready, key=rank.__getitem__)
        order.append(by_name[first])
        del waiting[first]
        for before in waiting.values():
            before.discard(first)
    return order


def resolve_sources(order: Sequence[Entry]) -> dict[str, dict[str, str | None]]:
    """For each entry (in run order), each kind it reads → the entry it reads it from: the latest one
    before it. `scan` → None when it is SOURCE; other kinds of the scan are the working scan's, and a
    kind no entry writes is absent (the stage falls back, as its Input declares)."""
    writes = {e.name: e.stage.outputs for e in order}
    out: dict[str, dict[str, str | None]] = {}
    for i, entry in enumerate(order):
        earlier = order[:i]
        found: dict[str, str | None] = {}
        for inp in entry.stage.inputs:
            if not in_scan(inp.kind):
                chosen = [n for n in source_entries(entry, inp, earlier) if inp.kind in writes[n]]
                if chosen:
                    found[inp.kind] = chosen[-1]
        scans = producers(SCAN, earlier)
        found[SCAN] = scans[-1] if scans else None
        out[entry.name] = found
    return out
