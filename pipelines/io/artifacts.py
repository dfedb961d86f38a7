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
import time
from collections.abc import Mapping
from contextlib import ExitStack
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from pipelines import __version__
from pipelines.io.atomic import atomic_directory
from pipelines.io.stage import StageResult

MANIFEST = "manifest.json"
# Files whose content is hashed for the fingerprint; every other file counts by (path, size, mtime).
_CONTENT_SUFFIXES = {".json", ".parquet", ".toml", ".txt", ".ply", ".glb"}
_CONTENT_MAX_BYTES = 64 << 20


def fingerprint_inputs(paths: list[Path]) -> str:
    """A stable digest of input files/folders: tables and metadata by content, images by stat."""
    h = hashlib.sha256()
    for root in sorted(Path(p).absolute() for p in paths):
        files = [root] if root.is_file() else sorted(q for q in root.rglob("*") if q.is_file())
        for f in files:
            rel = f.name if f == root else str(f.relative_to(root))
            if any(part.startswith(".") for part in Path(rel).parts):
                continue
            st = f.stat()
            h.update(f"{root.name}/{rel}\0{st.st_size}\0".encode())
            if f.suffix.lower() in _CONTENT_SUFFIXES and st.st_size <= _CONTENT_MAX_BYTES:
                h.update(hashlib.sha256(f.read_bytes()).digest())
            else:
                h.update(str(st.st_mtime_ns).encode())
    return h.hexdigest()


def fingerprint_config(config: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def read_manifest(stage_dir: Path) -> dict[str, Any] | None:
    """The manifest of a finished stage folder, or None if there is none (or it is unreadable)."""
    try:
        return json.loads((stage_dir / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return None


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
    ):
        self.stage = stage
        self.final = Path(out_root) / stage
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
        self.up_to_date = False
        self._stack = ExitStack()
        self.dir: Path | None = None

    @property
    def result(self) -> StageResult:
        return StageResult(
            self.stage, self.final, self.counts, self.timings_s, self.up_to_date, self.warnings
        )

    def __enter__(self) -> StageOutput:
        self._t0 = time.perf_counter()
        self._started = datetime.now(UTC).isoformat(timespec="seconds")
        self._input_fp = fingerprint_inputs(self.inputs)
        self._config_fp = fingerprint_config(self.config)
        old = read_manifest(self.final)
        if (
            not self.force
            and old is not None
            and old.get("input_fingerprint") == self._input_fp
            and old.get("config_fingerprint") == self._config_fp
            and old.get("semmap_version") == __version__
        ):
            self.up_to_date = True
            self.counts = dict(old.get("counts", {}))
            self.timings_s = dict(old.get("timings_s", {}))
            return self
        self.dir = self._stack.enter_context(atomic_directory(self.final, overwrite=True))
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> bool:
        if exc_type is None and not self.up_to_date:
            self.timings_s.setdefault("total", round(time.perf_counter() - self._t0, 3))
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
                "warnings": self.warnings,
            }
            (self.dir / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str) + "\n")
        return bool(self._stack.__exit__(exc_type, exc, tb))
