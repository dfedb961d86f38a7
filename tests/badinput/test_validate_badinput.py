"""`semmap validate` on scans with one thing broken: exit 2, one line naming the file, nothing written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET, GT_DIR, SCAN_JSON
from tests.badinput.helpers import (
    Case,
    Rows,
    assert_one_line_error,
    edit_camera,
    edit_json,
    edit_rows,
    frame_file,
    garbage,
    remove,
    run_cli,
    set_row,
    snapshot,
    truncate,
    write_image,
    write_text,
)
from tests.factories import make_scan

W, H = 64, 48
BAD = 3  # the row whose frame gets broken
IDENTITY = np.eye(4).reshape(16).tolist()


def _image(scan: Path, column: str, img: np.ndarray) -> Path:
    return write_image(frame_file(scan, column, BAD), img)


def _jpeg_rgb(scan: Path) -> Path:
    """Row BAD's rgb re-encoded as a JPEG, then cut in half (libjpeg decodes that with a warning only)."""
    png = frame_file(scan, "rgb", BAD)
    jpg = png.with_suffix(".jpg")
    write_image(jpg, cv2.imread(str(png)))
    png.unlink()
    edit_rows(set_row(BAD, rgb=str(jpg.relative_to(scan))))(scan)
    return truncate(jpg)


def _pose(scan: Path, T: np.ndarray) -> Path:
    return edit_rows(set_row(BAD, T_world_cam=np.asarray(T, float).reshape(16).tolist()))(scan)


def _detections(scan: Path, at: int | None = None, drop: str | None = None, **column: object) -> Path:
    """A detections.parquet of 3 rows (frames 0–2, without masks), valid for the factory's 2 labels
    unless `column` overrides one (in row `at`, else in every row) or `drop` drops one."""
    path = scan / DETECTIONS_PARQUET
    row = {
        "frame": 0, "det": 0, "label": "chair", "label_index": 0, "score": 0.9, "probs": [0.6, 0.4],
        "box": [1, 2, 3, 4], "mask": "", "kind": "thing",
    }  # fmt: skip
    rows = [{**row, "frame": f, **(column if at in (None, f) else {})} for f in range(3)]
    if drop:
        rows = [{k: v for k, v in r.items() if k != drop} for r in rows]
    pq.write_table(pa.Table.from_pylist(rows), path)
    return path


def _missing_masks(scan: Path, rows: tuple[int, ...]) -> Path:
    """Detections with masks (frames 0–2) whose mask files at `rows` are absent; the file at fault is
    that mask when one is missing, detections.parquet when several are."""
    (scan / "masks").mkdir()
    names = [f"masks/{f:06d}_000.png" for f in range(3)]
    for i, name in enumerate(names):
        if i not in rows:
            write_image(scan / name, np.full((H, W), 255, np.uint8))
    path = _detections(scan)
    table = pq.read_table(path)
    pq.write_table(table.set_column(table.schema.get_field_index("mask"), "mask", pa.array(names)), path)
    return scan / names[rows[0]] if len(rows) == 1 else path


def _dangling_rgb(scan: Path) -> Path:
    """Row BAD's rgb a symlink (as `import --link` makes) to a file that has gone."""
    rgb = frame_file(scan, "rgb", BAD)
    gone = scan.parent / "moved.png"
    rgb.rename(gone)
    rgb.symlink_to(gone)
    gone.unlink()
    return rgb


def _stretched_rotation() -> np.ndarray:
    T = np.eye(4)
    T[0, 0] = 1.01
    return T


def _non_psd_cov(scan: Path) -> Path:
    cov = np.eye(6)
    cov[0, 0] = -1.0
    return edit_rows(set_row(BAD, pose_cov=cov.reshape(36).tolist()))(scan)


def _same_as_previous(key: str) -> Callable[[Rows], None]:
    def edit(rows: Rows) -> None:
        rows[BAD][key] = rows[BAD - 1][key]

    return edit


CASES = [
    Case("missing_scan_json", lambda s: remove(s / SCAN_JSON), "missing"),
    Case("scan_json_not_json", lambda s: garbage(s / SCAN_JSON), "unreadable JSON"),
    Case("scan_json_not_object", lambda s: write_text(s / SCAN_JSON, "[1, 2]"), "must hold a JSON object"),
    Case(
        "unknown_format_version",
        lambda s: edit_json(s / SCAN_JSON, lambda d: d.update(format="semmap-scan/9")),
        "unknown format version 'semmap-scan/9'",
    ),
    Case("missing_camera_key", edit_camera(fy=None), "camera must have the keys"),
    Case("camera_value_not_number", edit_camera(cx="middle"), "camera cx must be a number, got 'middle'"),
    Case("camera_number_as_string", edit_camera(fx="57.6"), "camera fx must be a number, got '57.6' (str)"),
    Case("camera_width_as_string", edit_camera(width="64"), "camera width must be a number, got '64' (str)"),
    Case("camera_width_bool", edit_camera(width=True), "camera width must be a number, got True (bool)"),
    Case("camera_width_fraction", edit_camera(width=64.5), "camera width must be an integer, got 64.5"),
    Case("camera_value_null", edit_camera(cy=float("nan")), "camera values must be finite"),
    Case(
        "name_not_string",
        lambda s: edit_json(s / SCAN_JSON, lambda d: d.update(name=7)),
        "name must be a string, got 7",
    ),
    Case(
        "source_not_object",
        lambda s: edit_json(s / SCAN_JSON, lambda d: d.update(source="tum")),
        "source must be a JSON object",
    ),
    Case(
        "duplicate_labels",
        lambda s: edit_json(s / SCAN_JSON, lambda d: d.update(labels=["chair", "chair"])),
        "labels must be unique",
    ),
    Case("negative_focal_length", edit_camera(fx=-57.6), "focal length must be positive"),
    Case("zero_width", edit_camera(width=0), "camera size must be positive"),
    Case("zero_depth_scale", edit_camera(depth_scale=0), "depth_scale must be positive"),
    Case("missing_frames_parquet", lambda s: remove(s / FRAMES_PARQUET), "missing"),
    Case("garbage_frames_parquet", lambda s: garbage(s / FRAMES_PARQUET), "unreadable Parquet"),
    Case("truncated_frames_parquet", lambda s: truncate(s / FRAMES_PARQUET), "unreadable Parquet"),
    Case(
        "frames_missing_column",
        edit_rows(
            lambda rows: [{k: v for k, v in r.items() if k != "timestamp"} for r in rows], infer_schema=True
        ),
        "missing columns: timestamp",
    ),
    Case(
        "frames_column_wrong_type",
        edit_rows(lambda rows: [{**r, "rgb": 7} for r in rows], infer_schema=True),
        "column rgb must be string, got int64",
    ),
    Case("empty_scan", edit_rows(lambda rows: rows[:0]), "empty scan (no frames)"),
    Case(
        "duplicate_timestamps",
        edit_rows(_same_as_previous("timestamp")),
        "duplicate timestamps (e.g. 0.066667)",
    ),
    Case("timestamps_not_increasing", edit_rows(lambda rows: rows[::-1]), "timestamps must increase"),
    Case("duplicate_frame_ids", edit_rows(_same_as_previous("frame")), "duplicate frame ids"),
    Case("truncated_png_rgb", lambda s: truncate(frame_file(s, "rgb", BAD)), "unreadable or truncated image"),
    Case("truncated_jpg_rgb", _jpeg_rgb, "unreadable or truncated image"),
    Case("dangling_rgb_symlink", _dangling_rgb, "missing"),
    Case("missing_rgb", lambda s: remove(frame_file(s, "rgb", BAD)), "missing"),
    Case(
        "garbage_depth", lambda s: garbage(frame_file(s, "depth", BAD)), "unreadable or truncated depth image"
    ),
    Case("missing_depth", lambda s: remove(frame_file(s, "depth", BAD)), "missing"),
    Case("depth_8bit", lambda s: _image(s, "depth", np.full((H, W), 20, np.uint8)), "depth must be 16-bit"),
    Case(
        "depth_3_channels",
        lambda s: _image(s, "depth", np.full((H, W, 3), 2000, np.uint16)),
        "depth must be single-channel, got 3 channels",
    ),
    Case(
        "depth_wrong_size",
        lambda s: _image(s, "depth", np.full((H // 2, W // 2), 2000, np.uint16)),
        f"depth is {W // 2}×{H // 2}, the camera is {W}×{H}",
    ),
    Case(
        "rgb_wrong_size",
        lambda s: _image(s, "rgb", np.zeros((H + 1, W, 3), np.uint8)),
        f"image is {W}×{H + 1}, the camera is {W}×{H}",
    ),
    Case(
        "depth_no_valid_pixel",
        lambda s: _image(s, "depth", np.zeros((H, W), np.uint16)),
        "depth image has no valid pixel",
    ),
    Case(
        "nan_pose", lambda s: _pose(s, np.full((4, 4), np.nan)), "(frame 3): pose has NaN or infinite values"
    ),
    Case("non_orthonormal_pose", lambda s: _pose(s, _stretched_rotation()), "(frame 3): pose is not a rigid"),
    Case(
        "non_psd_pose_cov",
        _non_psd_cov,
        "(frame 3): pose_cov is not a finite symmetric positive semi-definite",
    ),
    Case("mixed_depth", edit_rows(set_row(BAD, depth=None)), "7 frames have depth and 1 do not"),
    Case("detections_unreadable", lambda s: garbage(_detections(s)), "unreadable detections"),
    Case(
        "detections_probs_not_a_list",
        lambda s: _detections(s, probs=0.5),
        "column probs must be list of numbers, got double",
    ),
    Case("detections_box_of_3", lambda s: _detections(s, box=[1, 2, 3]), "every box must have 4 values"),
    Case(
        "detections_wrong_probs_length",
        lambda s: _detections(s, probs=[0.2] * 5),
        "probs must have 2 or 3 values, got 5",
    ),
    Case(
        "rgb_absolute_path",
        edit_rows(set_row(BAD, rgb="/etc/passwd")),
        "row 3 (frame 3): rgb path '/etc/passwd' leaves the scan folder (stored paths are relative,",
    ),
    Case(
        "depth_parent_path",
        edit_rows(set_row(BAD, depth="../x.png")),
        "row 3 (frame 3): depth path '../x.png' leaves the scan folder",
    ),
    Case(
        "rgb_climbing_path",
        edit_rows(set_row(BAD, rgb="rgb/../../scan2/rgb/000003.png")),
        "row 3 (frame 3): rgb path 'rgb/../../scan2/rgb/000003.png' leaves the scan folder",
    ),
    Case(
        "detections_missing_column",
        lambda s: _detections(s, drop="kind"),
        "missing columns: kind",
    ),
    Case(
        "detections_nan_box",
        lambda s: _detections(s, at=1, box=[1, float("nan"), 3, 4]),
        "row 1 (frame 1): box has NaN or infinite values: [1.0, nan, 3.0, 4.0]",
    ),
    Case(
        "detections_inverted_box",
        lambda s: _detections(s, at=1, box=[3, 2, 1, 4]),
        "row 1 (frame 1): box is inverted (x1 < x0 or y1 < y0): [3.0, 2.0, 1.0, 4.0]",
    ),
    Case(
        "detections_inverted_box_y",
        lambda s: _detections(s, at=1, box=[1, 4, 3, 2]),
        "row 1 (frame 1): box is inverted (x1 < x0 or y1 < y0): [1.0, 4.0, 3.0, 2.0]",
    ),
    Case(
        "detections_score_above_1",
        lambda s: _detections(s, at=1, score=1.5),
        "row 1 (frame 1): score must be in [0, 1], got 1.5",
    ),
    Case(
        "detections_nan_score",
        lambda s: _detections(s, at=1, score=float("nan")),
        "row 1 (frame 1): score must be in [0, 1], got nan",
    ),
    Case(
        "detections_negative_probs",
        lambda s: _detections(s, at=1, probs=[-0.2, 1.2]),
        "row 1 (frame 1): probs must be finite and in [0, 1]",
    ),
    Case(
        "detections_label_index_out_of_range",
        lambda s: _detections(s, at=1, label_index=3),
        "row 1 (frame 1): label_index must be in [-1, 2], got 3",
    ),
    Case(
        "detections_unknown_kind",
        lambda s: _detections(s, at=1, kind="object"),
        "row 1 (frame 1): kind must be 'thing' or 'stuff', got 'object'",
    ),
    Case(
        "detections_unknown_frame",
        lambda s: _detections(s, frame=99),
        "frame 99 is not in frames.parquet",
    ),
    Case(
        "mask_absolute_path",
        lambda s: _detections(s, at=1, mask="/etc/passwd"),
        "row 1 (frame 1): mask path '/etc/passwd' leaves the scan folder",
    ),
    Case(
        "mask_parent_path",
        lambda s: _detections(s, at=1, mask="masks/../../x.png"),
        "row 1 (frame 1): mask path 'masks/../../x.png' leaves the scan folder",
    ),
    Case(
        "mask_missing",
        lambda s: _missing_masks(s, (1,)),
        "missing mask file (detections.parquet row 1, frame 1)",
    ),
    Case(
        "masks_missing",
        lambda s: _missing_masks(s, (1, 2)),
        "2 of 3 mask files are missing; first: row 1, frame 1: ",
    ),
    Case("gt_unreadable", lambda s: write_text(s / GT_DIR / "floorplan.json", "{walls: ["), "unreadable"),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_validate_reports_bad_input(case: Case, tmp_path: Path) -> None:
    scan = make_scan(tmp_path / "scan")
    bad_file = case.breaks(scan)
    before = snapshot(scan)
    result = run_cli("validate", scan)
    assert_one_line_error(result, bad_file, case.problem)
    assert snapshot(scan) == before


def test_validate_missing_folder(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere"
    assert_one_line_error(run_cli("validate", missing), missing, "not a directory")
    assert not missing.exists()


def test_verbose_keeps_one_line_per_problem(tmp_path: Path) -> None:
    """validate reports problems, it does not raise: -v adds no traceback there either."""
    scan = make_scan(tmp_path / "scan")
    bad = truncate(frame_file(scan, "rgb", BAD))
    assert_one_line_error(run_cli("validate", "-v", scan), bad, "truncated")


def test_valid_factory_scan_passes(tmp_path: Path) -> None:
    """The corpus' starting point is valid: every failure above comes from the one broken thing."""
    result = run_cli("validate", make_scan(tmp_path / "scan"))
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
