"""The order stages run in, derived from what each stage declares it reads and writes (registry.py):
a stage runs after the pipeline's producers of every kind it reads (of its fallback kind when no stage
writes the kind itself), ties in registry order.

Kinds of the scan (`scan`, `scan.detections`) need no producer: the scan given may hold them. Any other
kind a stage requires must have a producer in the pipeline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from pipelines.errors import ConfigError
from pipelines.io.inputs import Input, in_scan
from pipelines.runner.registry import StageDef


def producers(kind: str, chosen: Sequence[str], registry: Mapping[str, StageDef]) -> list[str]:
    """The chosen stages that write `kind`, in registry order."""
    return [n for n in registry if n in chosen and kind in registry[n].outputs]


def source_stages(
    stage: StageDef, inp: Input, chosen: Sequence[str], registry: Mapping[str, StageDef]
) -> list[str]:
    """The chosen stages `stage` reads `inp` from: the producers of its kind, else of its fallback."""
    for kind in (inp.kind, inp.fallback):
        found = [] if kind is None else [n for n in producers(kind, chosen, registry) if n != stage.name]
        if found:
            return found
    return []


def predecessors(stage: StageDef, chosen: Sequence[str], registry: Mapping[str, StageDef]) -> set[str]:
    """The chosen stages that must run before `stage`."""
    return {n for inp in stage.inputs for n in source_stages(stage, inp, chosen, registry)}


def missing_input(stage: StageDef, chosen: Sequence[str], registry: Mapping[str, StageDef]) -> str | None:
    """The problem of the first required input that no chosen stage writes (and the scan cannot hold),
    or None."""
    for inp in stage.inputs:
        if inp.optional or in_scan(inp.kind) or source_stages(stage, inp, chosen, registry):
            continue
        writers = " or ".join(map(repr, producers(inp.kind, list(registry), registry)))
        return f"stage {stage.name!r} needs {writers} in `stages` (it reads {inp.kind})"
    return None


def dependency_order(names: Sequence[str], registry: Mapping[str, StageDef], source: Path) -> list[str]:
    """`names` sorted so that every stage follows its predecessors (Kahn's algorithm, taking the ready
    stage first in registry order). ConfigError (naming `source`) for a missing required input."""
    for name in names:
        problem = missing_input(registry[name], names, registry)
        if problem:
            raise ConfigError(source, problem)
    rank = {name: i for i, name in enumerate(registry)}
    waiting = {name: predecessors(registry[name], names, registry) for name in names}
    order: list[str] = []
    while waiting:
        ready = [n for n, before in waiting.items() if not before]
        if not ready:
            raise ConfigError(source, f"stages {', '.join(sorted(waiting))} depend on each other")
        first = min(ready, key=rank.__getitem__)
        order.append(first)
        del waiting[first]
        for before in waiting.values():
            before.discard(first)
    return order
