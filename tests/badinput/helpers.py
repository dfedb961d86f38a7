"""Building blocks for the bad-input corpus: run the CLI, break one thing of a valid input, check."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from click.testing import CliRunner, Result

from pipelines.io.scan_format import FRAMES_PARQUET, SCAN_JSON
from semmap_cli.main import cli

Rows = list[dict[str, Any]]


@dataclass(frozen=True)
class Case:
    """One way to break a valid input: `breaks` edits it in place and returns the file at fault."""

    name: str
    breaks: Callable[[Path], Path]
    problem: str
    args: tuple[str, ...] = field(default=())


def run_cli(*args: str | Path) -> Result:
    """Invoke `semmap ARGS` in-process; stdout and stderr are captured separately."""
    return CliRunner().invoke(cli, [str(a) for a in args])


def snapshot(root: Path) -> dict[str, int]:
    """Every path under root (hidden ones included) with its size, to prove nothing was written."""
    if not root.exists():
        return {}
    return {str(p.relative_to(root)): p.lstat().st_size for p in sorted(root.rglob("*"))}


def assert_one_line_error(result: Result, path: Path | str, problem: str, code: int = 2) -> str:
    """Exit code `code`, no traceback, and stderr is exactly one `error:` line naming path and problem."""
    assert result.exit_code == code, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("error: "), line
    assert str(path) in line, (str(path), line)
    assert problem in line, (problem, line)
    return line


# -- editing a scan folder ------------------------------------------------------------------------


def edit_json(path: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return path


def edit_camera(**values: Any) -> Callable[[Path], Path]:
    """A case builder setting (or, with None, removing) camera keys of scan.json."""

    def edit(data: dict[str, Any]) -> None:
        for k, v in values.items():
            if v is None:
                data["camera"].pop(k)
            else:
                data["camera"][k] = v

    return lambda scan: edit_json(scan / SCAN_JSON, edit)


def edit_rows(edit: Callable[[Rows], Rows | None], *, infer_schema: bool = False) -> Callable[[Path], Path]:
    """A case builder rewriting frames.parquet (edit mutates the rows or returns new ones).

    The table keeps the format's schema unless `infer_schema`, for rows that no longer fit it.
    """

    def build(scan: Path) -> Path:
        path = scan / FRAMES_PARQUET
        table = pq.read_table(path)
        rows = table.to_pylist()
        new = edit(rows)
        rows = rows if new is None else new
        pq.write_table(pa.Table.from_pylist(rows, schema=None if infer_schema else table.schema), path)
        return path

    return build


def set_row(i: int, **values: Any) -> Callable[[Rows], None]:
    def edit(rows: Rows) -> None:
        rows[i].update(values)

    return edit


def frame_file(scan: Path, column: str, i: int) -> Path:
    """The image file of row i (column 'rgb' or 'depth')."""
    return scan / pq.read_table(scan / FRAMES_PARQUET).column(column)[i].as_py()


def write_image(path: Path, img: np.ndarray) -> Path:
    path.unlink(missing_ok=True)
    assert cv2.imwrite(str(path), img)
    return path


def truncate(path: Path) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def garbage(path: Path) -> Path:
    path.write_bytes(b"\x00garbage, not what the name says\xff" * 8)
    return path


def write_text(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def remove(path: Path) -> Path:
    path.unlink()
    return path


# -- a Redwood/Open3D source folder ---------------------------------------------------------------


def make_redwood_source(root: Path, frames: int = 5, width: int = 64, height: int = 48) -> Path:
    """A tiny Redwood layout (color/*.jpg, depth/*.png in mm, trajectory.log) of a camera facing a wall."""
    rng = np.random.default_rng(1)
    (root / "color").mkdir(parents=True)
    (root / "depth").mkdir()
    log = []
    for i in range(frames):
        write_image(root / "color" / f"{i:05d}.jpg", rng.integers(0, 255, (height, width, 3), np.uint8))
        write_image(root / "depth" / f"{i:05d}.png", np.full((height, width), 2000, np.uint16))
        T = np.eye(4)
        T[0, 3] = 0.05 * i
        log.append(f"{i} {i} {i + 1}")
        log += [" ".join(f"{x:.6f}" for x in row) for row in T]
    (root / "trajectory.log").write_text("\n".join(log) + "\n")
    return root
