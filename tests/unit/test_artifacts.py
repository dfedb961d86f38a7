"""The artifact store: atomic stage folders with a manifest, skipped when inputs and config are unchanged."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest

from pipelines import __version__
from pipelines.io import artifacts
from pipelines.io.artifacts import (
    MANIFEST,
    StageOutput,
    fingerprint_config,
    fingerprint_inputs,
    read_manifest,
)

CONFIG = {"voxel_m": 0.05, "backend": "boxes"}


class StageFailedError(Exception):
    """An error raised inside a stage's block."""


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    scan = tmp_path / "scan"
    (scan / "rgb").mkdir(parents=True)
    (scan / "scan.json").write_text('{"name": "a"}')
    (scan / "rgb" / "000000.png").write_bytes(b"png bytes")
    return scan


def _run(
    out: Path, inputs: Path, config: dict[str, Any] = CONFIG, *, force: bool = False, walls: int = 12
) -> StageOutput:
    """One stage run writing walls.txt and a count; returns the finished StageOutput."""
    with StageOutput(out, "floorplan", config, inputs=[inputs], force=force) as st:
        if not st.up_to_date:
            (st.dir / "walls.txt").write_text(f"{walls} walls")
            st.counts["walls"] = walls
            st.warnings.append("frame 3 skipped")
    return st


def _leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith(".")) if out.exists() else []


def test_manifest_records_the_run(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    st = _run(out, inputs)
    stage_dir = out / "floorplan"
    assert st.up_to_date is False and st.result.out_dir == stage_dir
    assert (stage_dir / "walls.txt").read_text() == "12 walls"
    m = json.loads((stage_dir / MANIFEST).read_text())
    assert set(m) == {
        "stage",
        "semmap_version",
        "config",
        "config_fingerprint",
        "inputs",
        "input_fingerprint",
        "started",
        "finished",
        "counts",
        "timings_s",
        "warnings",
        "warnings_total",
        "warnings_file",
    }
    assert m["stage"] == "floorplan"
    assert m["semmap_version"] == __version__
    assert m["config"] == CONFIG
    assert m["config_fingerprint"] == fingerprint_config(CONFIG)
    assert m["inputs"] == [str(inputs.absolute())]
    assert m["input_fingerprint"] == fingerprint_inputs([inputs])
    assert datetime.fromisoformat(m["started"]) <= datetime.fromisoformat(m["finished"])
    assert m["counts"] == {"walls": 12}
    assert m["timings_s"]["total"] >= 0
    assert m["warnings"] == ["frame 3 skipped"]
    assert m["warnings_total"] == 1 and m["warnings_file"] == "warnings.txt"
    assert (stage_dir / "warnings.txt").read_text() == "frame 3 skipped\n"
    assert _leftovers(out) == []
    assert read_manifest(stage_dir) == m


def test_unchanged_rerun_is_skipped(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    before = (out / "floorplan" / MANIFEST).read_text()
    st = _run(out, inputs, walls=99)
    assert st.up_to_date and st.dir is None
    assert st.result.skipped and st.result.counts == {"walls": 12}
    assert (out / "floorplan" / "walls.txt").read_text() == "12 walls"
    assert (out / "floorplan" / MANIFEST).read_text() == before


def _touch_image(inputs: Path) -> None:
    """Same size, new mtime: images count by stat, not content."""
    img = inputs / "rgb" / "000000.png"
    st = img.stat()
    os.utime(img, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))


def _edit_json(inputs: Path) -> None:
    """Same size and mtime, new content: metadata counts by content."""
    path = inputs / "scan.json"
    st = path.stat()
    path.write_text('{"name": "b"}')
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))


def _add_file(inputs: Path) -> None:
    (inputs / "rgb" / "000001.png").write_bytes(b"more")


@pytest.mark.parametrize("change", [_touch_image, _edit_json, _add_file], ids=lambda f: f.__name__)
def test_changed_input_reruns(change: Callable[[Path], None], tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    change(inputs)
    st = _run(out, inputs, walls=7)
    assert not st.up_to_date
    assert (out / "floorplan" / "walls.txt").read_text() == "7 walls"
    assert read_manifest(out / "floorplan")["input_fingerprint"] == fingerprint_inputs([inputs])


def test_hidden_input_files_are_ignored(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    (inputs / ".DS_Store").write_bytes(b"x")
    assert _run(out, inputs).up_to_date


def test_changed_config_reruns(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    st = _run(out, inputs, {**CONFIG, "voxel_m": 0.1}, walls=5)
    assert not st.up_to_date
    assert read_manifest(out / "floorplan")["config"]["voxel_m"] == 0.1
    assert fingerprint_config({"b": 1, "a": 2}) == fingerprint_config({"a": 2, "b": 1})


def test_force_reruns(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    st = _run(out, inputs, force=True, walls=3)
    assert not st.up_to_date
    assert (out / "floorplan" / "walls.txt").read_text() == "3 walls"
    assert _leftovers(out) == []


def test_new_semmap_version_reruns(tmp_path: Path, inputs: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    monkeypatch.setattr(artifacts, "__version__", "99.0")
    assert not _run(out, inputs).up_to_date
    assert read_manifest(out / "floorplan")["semmap_version"] == "99.0"


def test_unreadable_manifest_reruns(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    (out / "floorplan" / MANIFEST).write_text("{half")
    assert read_manifest(out / "floorplan") is None
    assert not _run(out, inputs).up_to_date


@pytest.mark.parametrize("error", [StageFailedError, KeyboardInterrupt])
def test_error_in_block_leaves_nothing(error: type[BaseException], tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(error), StageOutput(out, "floorplan", CONFIG, inputs=[inputs]) as st:
        (st.dir / "walls.txt").write_text("half")
        raise error()
    assert not out.exists(), "the stage folder, its temporary folder and the out folder it made are gone"


@pytest.mark.parametrize("error", [StageFailedError, KeyboardInterrupt])
def test_error_in_block_keeps_the_previous_output(
    error: type[BaseException], tmp_path: Path, inputs: Path
) -> None:
    out = tmp_path / "out"
    _run(out, inputs)
    good = {p.name: p.read_bytes() for p in (out / "floorplan").iterdir()}
    with pytest.raises(error), StageOutput(out, "floorplan", CONFIG, inputs=[inputs], force=True) as st:
        (st.dir / "walls.txt").write_text("half")
        raise error()
    assert {p.name: p.read_bytes() for p in (out / "floorplan").iterdir()} == good
    assert _leftovers(out) == []
    assert _run(out, inputs).up_to_date, "the kept output is still recognized as up to date"


def test_interrupted_while_writing_the_manifest_leaves_nothing(
    tmp_path: Path, inputs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A signal can land after the block, while the manifest is written: the folder must still go."""

    def interrupted(*args: Any, **kwargs: Any) -> str:
        raise KeyboardInterrupt

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt), StageOutput(out, "floorplan", CONFIG, inputs=[inputs]) as st:
        (st.dir / "walls.txt").write_text("12 walls")
        monkeypatch.setattr(artifacts.json, "dumps", interrupted)  # the manifest's, after the block
    assert not out.exists()
