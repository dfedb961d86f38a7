"""The artifact store: `OUT/<stage>/` written atomically with a manifest, skipped when up to date.

    with StageOutput(out_root, "floorplan", config, inputs=[scan.root], force=force) as st:
        if st.up_to_date:
            return st.result
        ...write files into st.dir...
        st.counts["walls"] = 12

On a clean exit the manifest is written and the folder renamed into place; on an exception nothing
is left behind. A rerun with the same inputs, configuration and semmap version is skipped. A stage that
reads another stage's artifacts passes `artifacts={"scan": ..., "detections": ...}`, recorded as the
manifest's `artifacts` (the chain of stages a result came from).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Mapping
from contextlib import ExitStack
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from pipelines import __version__
from pipelines.io.atomic import atomic_directory, remove_leftovers
from pipelines.io.stage import SHOWN_WARNINGS, WARNINGS_FILE, StageResult
from pipelines.io.tables.reports import EVAL_DIR  # PRED/eval/TASK/: where `semmap eval` writes reports

MANIFEST = "manifest.json"
# Files whose content is hashed for the fingerprint; every other file counts by (path, size, mtime).
_CONTENT_SUFFIXES = {".json", ".parquet", ".toml", ".txt", ".ply", ".glb"}
_CONTENT_MAX_BYTES = 64 << 20


def fingerprint_inputs(paths: list[Path]) -> str:
    """A stable digest of input files/folders: tables and metadata by content, images by stat."""
    h = hashlib.sha256()
    for root in sorted(Path(p).absolute() for p in paths):
        for f in [root] if root.is_file() else _input_files(root):
            rel = f.name if f == root else str(f.relative_to(root))
            st = f.stat()
            h.update(f"{root.name}/{rel}\0{st.st_size}\0".encode())
            if f.suffix.lower() in _CONTENT_SUFFIXES and st.st_size <= _CONTENT_MAX_BYTES:
                h.update(hashlib.sha256(f.read_bytes()).digest())
            else:
                h.update(str(st.st_mtime_ns).encode())
    return h.hexdigest()


def _input_files(root: Path) -> list[Path]:
    """The files of an input folder that count, sorted: hidden ones (temporary folders included) are not
    inputs, and neither are the outputs semmap writes into the folder itself (`semmap floorplan SCAN
    SCAN`, `semmap eval TASK SCAN GT`): the top-level `eval/` report folder and every sub-folder that
    holds a stage manifest. Without this, a stage writing into its own input would never be up to date."""
    files = []
    for d, dirs, names in os.walk(root):  # like rglob: symlinked folders are not entered
        here = Path(d)
        dirs[:] = [
            n
            for n in dirs
            if not n.startswith(".")
            and not (here == root and n == EVAL_DIR)
            and not _is_stage_folder(here / n)
        ]
        files += [here / n for n in names if not n.startswith(".") and (here / n).is_file()]
    return sorted(files)


def _is_stage_folder(d: Path) -> bool:
    """Whether d is a finished stage's output folder (its manifest.json names a stage)."""
    manifest = read_manifest(d) if (d / MANIFEST).is_file() else None
    return isinstance(manifest, dict) and "stage" in manifest


def fingerprint_config(config: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def read_manifest(stage_dir: Path) -> dict[str, Any] | None:
    """The manifest of a finished stage folder, or None if there is none (or it is unreadable)."""
    try:
        return json.loads((stage_dir / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _current_manifest(stage_dir: Path, input_fp: str, config_fp: str) -> dict[str, Any] | None:
    """The manifest of stage_dir when these fingerprints and this semmap version made it, else None."""
    old = read_manifest(stage_dir)
    current = (
        isinstance(old, dict)
        and old.get("input_fingerprint") == input_fp
        and old.get("config_fingerprint") == config_fp
        and old.get("semmap_version") == __version__
    )
    return old if current else None


def is_up_to_date(out_root: str | Path, stage: str, config: dict[str, Any], *, inputs: list[Path]) -> bool:
    """Whether StageOutput(out_root, stage, config, inputs=inputs) would skip, found without writing:
    for a stage that must know before it makes the folder its record goes into (detect into a new scan
    folder)."""
    final = Path(out_root) / stage
    return _current_manifest(final, fingerprint_inputs(inputs), fingerprint_config(config)) is not None


class StageOutput:
    """Context manager owning one stage's output folder (see the module docstring)."""

    def __init__(
        self,
        out_root: str | Path,
        stage: str,
        config: dict[str, Any],
        *,
        inputs: list[Path],
        artifacts: Mapping[str, Path | None] | None = None,
        force: bool = False,
        folder: str | None = None,
    ):
        self.stage = stage
        # `folder`: the output folder's name when it is not the stage's (refine-poses writes a scan DST)
        self.final = Path(out_root) / (folder or stage)
        self.config = config
        self.inputs = [Path(p) for p in inputs]
        # the upstream artifacts read, by kind, as the manifest records them (docs/artifacts.md)
        self.artifacts = {
            k: None if p is None else str(Path(p).absolute()) for k, p in (artifacts or {}).items()
        }
        self.force = force
        self.counts: dict[str, Any] = {}
        self.timings_s: dict[str, float] = {}
        self.warnings: list[str] = []
        self._warnings_total: int | None = None  # read back from the manifest of an up-to-date run
        self.up_to_date = False
        self._stack = ExitStack()
        self.dir: Path | None = None

    @property
    def result(self) -> StageResult:
        result = StageResult(
            self.stage,
            self.final,
            self.counts,
            self.timings_s,
            self.up_to_date,
            self.warnings,
            self._warnings_total,
        )
        if result.total_warnings:
            result.warnings_file = self.final / WARNINGS_FILE
        return result

    def __enter__(self) -> StageOutput:
        self._t0 = time.perf_counter()
        self._started = datetime.now(UTC).isoformat(timespec="seconds")
        self._input_fp = fingerprint_inputs(self.inputs)
        self._config_fp = fingerprint_config(self.config)
        old = None if self.force else _current_manifest(self.final, self._input_fp, self._config_fp)
        if old is not None:
            self.up_to_date = True
            self.counts = dict(old.get("counts", {}))
            self.timings_s = dict(old.get("timings_s", {}))
            self.warnings = list(old.get("warnings", []))
            self._warnings_total = old.get("warnings_total", len(self.warnings))
            remove_leftovers(self.final)  # a run killed while swapping in this folder left its old one
            return self
        self.dir = self._stack.enter_context(atomic_directory(self.final, overwrite=True))
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> bool:
        if exc_type is None and not self.up_to_date:
            try:
                self._write_manifest()
            except BaseException as failed:  # e.g. SIGTERM while writing: the folder must still go
                self._stack.__exit__(type(failed), failed, failed.__traceback__)
                raise
        return bool(self._stack.__exit__(exc_type, exc, tb))

    def _write_manifest(self) -> None:
        """The full warning list into warnings.txt, then manifest.json (last: it marks the folder done)."""
        self.timings_s.setdefault("total", round(time.perf_counter() - self._t0, 3))
        if self.warnings:
            (self.dir / WARNINGS_FILE).write_text("".join(f"{w}\n" for w in self.warnings))
        manifest = {
            "stage": self.stage,
            "semmap_version": __version__,
            "config": self.config,
            "config_fingerprint": self._config_fp,
            "inputs": [str(p.absolute()) for p in self.inputs],
            "input_fingerprint": self._input_fp,
            **({"artifacts": self.artifacts} if self.artifacts else {}),
            "started": self._started,
            "finished": datetime.now(UTC).isoformat(timespec="seconds"),
            "counts": self.counts,
            "timings_s": self.timings_s,
            "warnings": self.warnings[:SHOWN_WARNINGS],
            "warnings_total": len(self.warnings),
            "warnings_file": WARNINGS_FILE if self.warnings else None,
        }
        (self.dir / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str) + "\n")
