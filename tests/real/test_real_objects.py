"""`semmap objects` on the 7-Scenes kitchen with YOLOX-Nano detections (masks from depth): a plausible map.

The kitchen is imported at every 20th of its 1000 frames (the suite's time budget; docs/objects.md
reports every 10th), detected with the shipped YOLOX-Nano, mapped with the default `ltc` preset. Each
mapped object's box must hold most of the points of the detections fused into it (associations.parquet):
each detection's mask back-projected with its frame's depth and pose by the stage's own
boxes.points.mask_points (the mask's depth samples without the parts it bled onto; no floor removal
here), so what is checked is the association and the fusion, not the masks `semmap detect` draws from
depth (they spread over the table under a cup, the wall around a screen). No two objects of one class
may overlap by more than IoU 0.5, and the kitchen's large furniture must be there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from pipelines.core.boxes3d import iou_matrix, points_in_box
from pipelines.io.config import resolve_config
from pipelines.io.detections import read_detections
from pipelines.io.masks import read_mask
from pipelines.io.scan_reader import Scan
from pipelines.objects.boxes.boxes_config import CONFIG, DEFAULT_PRESET, PRESETS
from pipelines.objects.boxes.points import mask_points
from pipelines.objects.inputs import FrameView
from semmap_cli.main import cli

pytestmark = pytest.mark.real_data

KITCHEN = "7scenes_redkitchen_1000"
YOLOX = "models/yolox_nano/yolox_nano.onnx"
MOST = 0.5


def semmap(*args: str | Path) -> None:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def kitchen_map(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("kitchen")
    scan, out = root / "kitchen", root / "out"
    semmap("import", "7scenes", shared_data / KITCHEN, scan, "--stride", 20, "--link", "-q")
    semmap("detect", scan, "--model", shared_data / YOLOX, "--arch", "yolox", "-q")
    semmap("objects", scan, out, "-q")
    return scan, out


def active_objects(out: Path) -> list[dict]:
    return [
        r for r in pq.read_table(out / "objects" / "objects.parquet").to_pylist() if r["status"] == "active"
    ]


def test_boxes_hold_the_points_of_their_detections(kitchen_map: tuple[Path, Path]) -> None:
    scan_dir, out = kitchen_map
    scan = Scan.open(scan_dir)
    dets = read_detections(scan.detections_path, n_labels=len(scan.meta.labels))
    row_of = {(int(f), int(d)): i for i, (f, d) in enumerate(zip(dets.frame, dets.det, strict=True))}
    index_of = {int(f): i for i, f in enumerate(scan.frame_ids)}
    links = pq.read_table(out / "objects" / "associations.parquet").to_pylist()
    config = resolve_config(CONFIG, PRESETS, DEFAULT_PRESET)
    objects = active_objects(out)
    assert objects
    W, H = scan.camera.width, scan.camera.height
    for obj in objects:
        points = []
        for link in (r for r in links if r["instance"] == obj["instance"]):
            frame = scan.load_frame(index_of[link["frame"]], rgb=False)
            row = row_of[link["frame"], link["det"]]
            mask = read_mask(scan_dir / dets.mask[row], W, H)
            view = FrameView(frame.depth, frame.T_world_cam, np.eye(6), scan.camera)
            got = mask_points(view, dets.box[row], mask, None, config)
            if got is not None:
                points.append(got.points)
        pts = np.concatenate(points)
        inside = points_in_box(pts, np.array(obj["centre"]), np.array(obj["size"]), obj["yaw"]).mean()
        assert inside >= MOST, (obj["instance"], obj["label"], round(float(inside), 3))


def test_no_two_objects_of_a_class_overlap(kitchen_map: tuple[Path, Path]) -> None:
    objects = active_objects(kitchen_map[1])
    boxes = [(np.array(o["centre"]), np.array(o["size"]), o["yaw"]) for o in objects]
    M = iou_matrix(boxes, boxes)
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            if objects[i]["label"] == objects[j]["label"]:
                assert M[i, j] <= 0.5, (objects[i]["instance"], objects[j]["instance"], objects[i]["label"])


def test_the_kitchen_furniture_is_mapped(kitchen_map: tuple[Path, Path]) -> None:
    labels = {o["label"] for o in active_objects(kitchen_map[1])}
    assert {"dining table", "chair", "tv"} <= labels, labels
