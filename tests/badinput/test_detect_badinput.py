"""`semmap detect` on bad models, label files, configurations and scans: exit 2, one line naming the file,
and the scan exactly as it was. A broken frame is skipped with a warning unless --strict."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pipelines.io.detections import Detections, write_detections
from pipelines.io.scan_format import DETECTIONS_PARQUET, FRAMES_PARQUET
from tests.badinput.helpers import (
    assert_one_line_error,
    edit_rows,
    frame_file,
    garbage,
    remove,
    run_cli,
    snapshot,
    truncate,
    write_text,
)
from tests.factories import make_scan

YOLOX = "models/yolox_nano/yolox_nano.onnx"
NANODET = "models/nanodet_m/nanodet_m_320.onnx"
BAD = 2  # the row whose frame gets broken


@pytest.fixture
def scan(tmp_path: Path) -> Path:
    return make_scan(tmp_path / "scan", frames=4, width=96, height=64)


def detect(scan: Path, model: Path | str, arch: str = "yolox", *extra: str):
    return run_cli("detect", scan, "--model", model, "--arch", arch, *extra)


def check(scan: Path, args: tuple, where: Path | str, problem: str) -> None:
    before = snapshot(scan)
    assert_one_line_error(detect(scan, *args), where, problem)
    assert snapshot(scan) == before


def test_missing_model(scan: Path, tmp_path: Path) -> None:
    model = tmp_path / "nowhere.onnx"
    check(scan, (model,), model, "missing (expected an ONNX model file)")


def test_not_an_onnx_file(scan: Path, tmp_path: Path) -> None:
    model = garbage(tmp_path / "model.onnx")
    check(scan, (model,), model, "not a loadable ONNX model")


def test_unknown_arch(scan: Path, tmp_path: Path) -> None:
    """--arch is a choice of the known architectures: a usage error naming them, the scan untouched."""
    model = write_text(tmp_path / "model.onnx", "never read")
    before = snapshot(scan)
    result = detect(scan, model, "ssd")
    assert result.exit_code == 2
    assert "Invalid value for '--arch': 'ssd' is not one of 'nanodet', 'yolox'." in result.stderr
    assert snapshot(scan) == before


def test_unknown_config_key(scan: Path, tmp_path: Path) -> None:
    check(scan, (tmp_path / "m.onnx", "yolox", "--set", "scoremin=0.2"), "--set", "unknown key 'scoremin'")


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [("batch", "0", "batch must be >= 1 (got 0)"), ("nms_iou", "1.5", "nms_iou must be in (0, 1] (got 1.5)")],
)
def test_out_of_range_config_value(scan: Path, tmp_path: Path, key: str, value: str, problem: str) -> None:
    check(scan, (tmp_path / "m.onnx", "yolox", "--set", f"{key}={value}"), "--set", problem)


def test_missing_scan(tmp_path: Path) -> None:
    result = detect(tmp_path / "none", tmp_path / "m.onnx")
    assert_one_line_error(result, tmp_path / "none", "not a directory")


def test_a_scan_without_images(scan: Path, tmp_path: Path) -> None:
    edit_rows(lambda rows: [{**r, "rgb": None} for r in rows])(scan)
    check(scan, (tmp_path / "m.onnx",), scan / FRAMES_PARQUET, "detection needs colour images")


# -- with the shipped models -------------------------------------------------------------------------


@pytest.mark.real_data
def test_a_nanodet_model_as_yolox(scan: Path, shared_data: Path) -> None:
    model = shared_data / NANODET
    check(scan, (model, "yolox"), model, "not a yolox model: expected one output [N, 2100, 5 + classes]")


@pytest.mark.real_data
def test_a_yolox_model_as_nanodet(scan: Path, shared_data: Path) -> None:
    model = shared_data / YOLOX
    check(scan, (model, "nanodet"), model, "not a nanodet model: expected outputs cls_pred_stride_S")


@pytest.mark.real_data
def test_an_input_size_the_model_does_not_have(scan: Path, shared_data: Path) -> None:
    model = shared_data / YOLOX
    check(scan, (model, "yolox", "--set", "input_size=320"), model, "input is fixed at 416×416")


@pytest.mark.real_data
@pytest.mark.parametrize(
    ("text", "where", "problem"),
    [
        ("chair\ntable\ntv\n", "model", "the model has 80 classes but"),
        ("chair\nchair\n", "labels", "duplicate class names: chair"),
        (None, "labels", "missing"),
    ],
)
def test_bad_label_files(
    scan: Path, shared_data: Path, tmp_path: Path, text, where: str, problem: str
) -> None:
    labels = tmp_path / "labels.txt"
    if text is not None:
        labels.write_text(text)
    model = shared_data / YOLOX
    check(scan, (model, "yolox", "--labels", labels), labels if where == "labels" else model, problem)


BreakFrame = Callable[[Path], Path]
BROKEN_FRAMES: dict[str, tuple[BreakFrame, str]] = {
    "truncated rgb": (lambda s: truncate(frame_file(s, "rgb", BAD)), "unreadable or truncated image"),
    "missing depth": (lambda s: remove(frame_file(s, "depth", BAD)), "missing"),
}


@pytest.mark.real_data
@pytest.mark.parametrize("case", list(BROKEN_FRAMES))
def test_a_broken_frame_fails_with_strict(scan: Path, shared_data: Path, case: str) -> None:
    breaks, problem = BROKEN_FRAMES[case]
    where = breaks(scan)
    check(scan, (shared_data / YOLOX, "yolox", "--strict"), where, problem)


@pytest.mark.real_data
@pytest.mark.parametrize("case", list(BROKEN_FRAMES))
def test_a_broken_frame_is_skipped_with_a_warning(scan: Path, shared_data: Path, case: str) -> None:
    breaks, problem = BROKEN_FRAMES[case]
    where = breaks(scan)
    result = detect(scan, shared_data / YOLOX, "yolox", "--json")
    assert result.exit_code == 0, result.output
    assert f"warning: skipping frame {BAD}: {where}: {problem}" in result.stderr
    assert (scan / DETECTIONS_PARQUET).is_file()
    summary = json.loads(result.stdout)
    assert summary["counts"]["frames"] == 3 and summary["counts"]["skipped_frames"] == 1
    assert any(str(where) in w for w in summary["warnings"])


@pytest.mark.real_data
def test_unreadable_earlier_detections(scan: Path, shared_data: Path) -> None:
    old = garbage(scan / DETECTIONS_PARQUET)
    check(scan, (shared_data / YOLOX,), old, "unreadable detections")


@pytest.mark.real_data
def test_a_stuff_row_whose_mask_is_gone(scan: Path, shared_data: Path) -> None:
    """The scan's detections hold one wall segment, whose mask file was deleted."""
    wall = Detections(
        frame=np.array([1], np.int32), det=np.array([0], np.int32), label=np.array(["wall"], object),
        label_index=np.array([-1], np.int32), score=np.ones(1, np.float32),
        probs=np.array([[0.0, 0.0, 1.0]], np.float32), box=np.array([[0.0, 0.0, 10.0, 10.0]], np.float32),
        mask=np.array(["masks/000001_000.png"], object), kind=np.array(["stuff"], object),
    )  # fmt: skip
    write_detections(scan / DETECTIONS_PARQUET, wall)
    check(scan, (shared_data / YOLOX,), scan / "masks/000001_000.png", "missing mask of a stuff row")
