"""`semmap eval localize` metrics on poses with known errors, and the map's plane assignment."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from eval.localize import pose_errors, score
from pipelines.core.se3 import make_T, so3_exp
from pipelines.localize.planes import segment_planes, wall_planes


def _poses(errors_m: list[float], errors_deg: list[float]) -> np.ndarray:
    return np.stack(
        [make_T(so3_exp([0, 0, np.radians(r)]), [t, 0, 0]) for t, r in zip(errors_m, errors_deg, strict=True)]
    )


def test_recalls_medians_and_failures() -> None:
    t = [0.005, 0.015, 0.04, 0.08, 0.2, 1.0]
    r = [0.5, 1.5, 4.0, 9.0, 1.0, 3.0]
    pred_T = _poses(t, r)
    pred_T = np.concatenate([pred_T, np.full((2, 4, 4), np.nan)])  # two queries not localized
    frames = np.arange(8)
    truth = {int(f): np.eye(4) for f in frames[:7]}  # query 7 has no truth
    report, _, _ = score(
        {"frame": frames, "localized": np.isfinite(pred_T).all(axis=(1, 2)), "T": pred_T,
         "time_s": np.full(8, 0.1), "time_match_s": np.full(8, 0.02)},
        truth,
    )  # fmt: skip
    assert report["queries"] == 8 and report["matched_to_gt"] == 7 and report["localized"] == 6
    assert report["localized_rate"] == 6 / 8
    assert report["recall_1cm_1deg"] == 1 / 7
    assert report["recall_2cm_2deg"] == 2 / 7
    assert report["recall_5cm_5deg"] == 3 / 7
    assert report["recall_10cm_10deg"] == 4 / 7
    assert report["recall_25cm_2deg"] == 3 / 7  # 0.2 m at 1° counts, 0.08 m at 9° does not
    assert report["recall_5m_10deg"] == 6 / 7
    assert np.isclose(report["median_t_m"], 0.08)  # 7 errors, one infinite: the 4th smallest
    assert np.isclose(report["localized_median_t_m"], (0.04 + 0.08) / 2)
    assert np.isclose(report["match_time_share"], 0.2) and report["time_median_s"] == 0.1


def test_pose_errors_against_closed_form() -> None:
    dt, dr = pose_errors(_poses([0.3], [30.0]), np.eye(4)[None])
    assert np.isclose(dt[0], 0.3) and np.isclose(dr[0], 30.0)


def _plane_points(rng: np.random.Generator) -> np.ndarray:
    floor = np.column_stack([rng.uniform(0, 4, 800), rng.uniform(0, 3, 800), rng.normal(0, 0.004, 800)])
    wall = np.column_stack(
        [rng.uniform(0, 4, 600), 3 + rng.normal(0, 0.004, 600), rng.uniform(0.2, 2.5, 600)]
    )
    clutter = rng.uniform([0, 0, 0.3], [4, 2.5, 1.5], (300, 3))
    return np.concatenate([floor, wall, clutter])


def test_segmented_planes_are_the_floor_and_the_wall() -> None:
    xyz = _plane_points(np.random.default_rng(0))
    label, planes = segment_planes(xyz, np.full(len(xyz), -1, np.int32), [], 0.02, 10, 150, 0.3)
    normals = {tuple(np.round(np.abs(p.normal))) for p in planes}
    assert (0.0, 0.0, 1.0) in normals and (0.0, 1.0, 0.0) in normals
    assert np.mean(label[:800] >= 0) > 0.95 and np.mean(label[800:1400] >= 0) > 0.95
    assert len(np.unique(label[:800][label[:800] >= 0])) == 1


def test_floorplan_walls_claim_their_points() -> None:
    xyz = _plane_points(np.random.default_rng(1))
    walls = pa.table({
        "wall": [1], "pps": [[np.pi / 2, -np.pi / 2, -3.0]], "normal": [[0.0, -1.0, 0.0]],
        "start": [[0.0, 3.0]], "end": [[4.0, 3.0]], "z_min": [0.0], "z_max": [2.6],
    })  # fmt: skip
    label, planes = wall_planes(xyz, walls, 0.02, 0.1)
    assert len(planes) == 1 and planes[0].source == "floorplan" and planes[0].wall == 1
    assert np.mean(label[800:1400] == 0) > 0.95 and np.mean(label[:800] == 0) < 0.02
