"""`semmap import redwood` on broken sources and options: exit 2, one line naming the file, no DST left."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from pipelines.io.scan_format import FRAMES_PARQUET
from pipelines.io.scan_writer import ScanWriter
from tests.badinput.helpers import (
    Case,
    assert_one_line_error,
    garbage,
    make_redwood_source,
    remove,
    run_cli,
    snapshot,
    truncate,
    write_image,
    write_text,
)

FRAMES = 5
BAD = 2  # the frame that gets broken


def _trajectory(src: Path) -> Path:
    return src / "trajectory.log"


def _edit_trajectory(src: Path, edit: str) -> Path:
    """Rewrite trajectory.log: 'drop_last' removes the last pose, 'word' puts a word in a matrix row,
    'nan' makes frame BAD's pose NaN."""
    path = _trajectory(src)
    lines = path.read_text().splitlines()
    if edit == "drop_last":
        lines = lines[:-5]
    elif edit == "word":
        lines[5 * BAD + 2] = "0 1 zero 0"
    elif edit == "nan":
        lines[5 * BAD + 1] = "nan 0 0 0"
    path.write_text("\n".join(lines) + "\n")
    return path


def _option_file(src: Path, text: str) -> Path:
    return write_text(src.parent / "redwood.toml", text)


def _no_src(src: Path) -> Path:
    shutil.rmtree(src)
    return src


def _dst_sibling_leftovers(dst: Path) -> list[Path]:
    return sorted(dst.parent.glob(f".{dst.name}.*"))


# Each builder breaks the source (or names a bad option) and returns the file the message must name;
# `args` are options after SRC DST; "{bad}" in them stands for the builder's result.
CASES = [
    Case("missing_trajectory", lambda s: remove(_trajectory(s)), "missing trajectory file"),
    Case("trajectory_fewer_poses", lambda s: _edit_trajectory(s, "drop_last"), "4 poses for 5 image pairs"),
    Case(
        "trajectory_malformed_line",
        lambda s: _edit_trajectory(s, "word"),
        f"line {5 * BAD + 1}: expected a header and four rows of a 4×4 matrix",
    ),
    Case(
        "depth_count_mismatch",
        lambda s: remove(s / "depth" / f"{BAD:05d}.png").parent,
        "4 depth images for 5 colour images",
    ),
    Case(
        "bad_rgbd_match_line",
        lambda s: write_text(s / "rgbd.match", "depth/00000.png\n"),
        "line 1: expected 'depth_path color_path'",
    ),
    Case(
        "first_colour_image_unreadable",
        lambda s: garbage(s / "color" / "00000.jpg"),
        "unreadable or truncated image",
    ),
    Case("missing_source_folder", _no_src, "source folder does not exist"),
    Case(
        "set_unknown_key",
        lambda s: Path("--set"),
        "unknown key 'fz' (valid keys: cx, cy, depth_scale, fps, fx, fy, trajectory)",
        ("--set", "fz=500"),
    ),
    Case("set_wrong_type", lambda s: Path("--set"), "fx must be a number, got 'wide'", ("--set", "fx=wide")),
    Case("set_without_value", lambda s: Path("--set"), "expected key=value, got 'fx'", ("--set", "fx")),
    Case("config_not_toml", lambda s: _option_file(s, "fx = = 3\n"), "not valid TOML", ("--config", "{bad}")),
    Case(
        "config_unknown_key",
        lambda s: _option_file(s, "[camera]\nfx = 500.0\n"),
        "unknown key 'camera.fx' (valid keys:",
        ("--config", "{bad}"),
    ),
    Case("config_missing", lambda s: s.parent / "absent.toml", "missing", ("--config", "{bad}")),
    Case(
        "negative_focal_length",
        lambda s: s.parent / "out" / "scan" / "scan.json",
        "cannot write this camera: focal length must be positive, got fx=-5.0",
        ("--set", "fx=-5"),
    ),
    Case(
        "strict_truncated_jpg",
        lambda s: truncate(s / "color" / f"{BAD:05d}.jpg"),
        "unreadable or truncated image",
        ("--strict",),
    ),
    Case(
        "strict_depth_no_valid_pixel",
        lambda s: write_image(s / "depth" / f"{BAD:05d}.png", np.zeros((48, 64), np.uint16)),
        "depth image has no valid pixel",
        ("--strict",),
    ),
    Case(
        "strict_nan_pose",
        lambda s: _edit_trajectory(s, "nan"),
        "pose has NaN or infinite values",
        ("--strict",),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_import_rejects_bad_input(case: Case, tmp_path: Path) -> None:
    src = make_redwood_source(tmp_path / "src", FRAMES)
    dst = tmp_path / "out" / "scan"
    bad = case.breaks(src)
    options = [a.format(bad=bad) for a in case.args]
    assert_one_line_error(run_cli("import", "redwood", src, dst, *options), bad, case.problem)
    assert not dst.exists()
    assert not dst.parent.exists(), "the parent folder the import created must go as well"


@pytest.mark.parametrize("value", ["abc", "0.02", "0.02,1,3", "-1,1", "nan,1", "0.02,inf"])
def test_pose_sigma_malformed_is_a_usage_error(value: str, tmp_path: Path) -> None:
    src = make_redwood_source(tmp_path / "src", FRAMES)
    dst = tmp_path / "scan"
    result = run_cli("import", "redwood", src, dst, "--pose-sigma", value)
    assert result.exit_code == 2, result.output
    assert "Invalid value for '--pose-sigma'" in result.stderr
    assert "Traceback" not in result.output
    assert not dst.exists() and not _dst_sibling_leftovers(dst)


def test_existing_dst_is_left_alone_without_force(tmp_path: Path) -> None:
    src = make_redwood_source(tmp_path / "src", FRAMES)
    dst = tmp_path / "scan"
    write_text(dst / "keep.txt", "mine")
    before = snapshot(dst)
    assert_one_line_error(run_cli("import", "redwood", src, dst), dst, "already exists (use --force")
    assert snapshot(dst) == before
    assert not _dst_sibling_leftovers(dst)
    assert run_cli("import", "redwood", src, dst, "--force").exit_code == 0
    assert not (dst / "keep.txt").exists() and (dst / FRAMES_PARQUET).is_file()


def test_corrupt_frame_is_skipped_with_a_warning(tmp_path: Path) -> None:
    src = make_redwood_source(tmp_path / "src", FRAMES)
    bad = truncate(src / "color" / f"{BAD:05d}.jpg")
    dst = tmp_path / "scan"
    result = run_cli("import", "redwood", src, dst, "--json")
    assert result.exit_code == 0, result.output
    warnings = result.stderr.strip().splitlines()
    assert len(warnings) == 1 and warnings[0].startswith("warning: skipping frame 2: ")
    assert str(bad) in warnings[0] and "unreadable or truncated image" in warnings[0]
    summary = json.loads(result.stdout)
    assert (summary["frames"], summary["skipped"]) == (FRAMES - 1, 1)
    assert summary["skipped_frames"] == [f"{BAD}: {bad}: unreadable or truncated image"]
    assert (
        json.loads((dst / "scan.json").read_text())["source"]["skipped_frames"] == summary["skipped_frames"]
    )
    frames = pq.read_table(dst / FRAMES_PARQUET).column("frame").to_pylist()
    assert frames == [f for f in range(FRAMES) if f != BAD]
    assert run_cli("validate", dst).exit_code == 0
    assert not _dst_sibling_leftovers(dst)


def test_valid_source_imports(tmp_path: Path) -> None:
    """The corpus' starting point is valid: every failure above comes from the one broken thing."""
    dst = tmp_path / "scan"
    result = run_cli("import", "redwood", make_redwood_source(tmp_path / "src", FRAMES), dst, "--strict")
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert pq.read_table(dst / FRAMES_PARQUET).num_rows == FRAMES


def test_ctrl_c_during_import_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    src = make_redwood_source(tmp_path / "src", FRAMES)
    dst = tmp_path / "out" / "scan"
    add_frame = ScanWriter.add_frame

    def interrupt_on_third(self: ScanWriter, frame: int, *args: object, **kwargs: object) -> None:
        if frame == BAD:
            raise KeyboardInterrupt
        add_frame(self, frame, *args, **kwargs)

    monkeypatch.setattr(ScanWriter, "add_frame", interrupt_on_third)
    result = run_cli("import", "redwood", src, dst)
    assert result.exit_code == 130
    assert result.stderr.strip() == "error: interrupted; nothing was written"
    assert not dst.parent.exists()
