"""Point level of the object-map evaluation (the ScanNet instance protocol): surface samples take
the predicted instance they fall in, masks are compared by IoU over samples, AP per class."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from eval.metrics import match_by_score, mean_of, scored_ap
from eval.objects.model import (
    BOX_IOUS,
    NO_INSTANCE,
    POINT_IOUS,
    SAMPLE_TOL_M,
    MapObjects,
    TruthObjects,
    count_labels,
)
from pipelines.core.boxes3d import points_in_box
from pipelines.core.voxel_hash import pack, voxel_centres, voxel_keys


def sample_instances_in_boxes(points: np.ndarray, boxes: MapObjects, tie: str = "smallest") -> np.ndarray:
    """(S,) the instance of the box each sample falls in (NO_INSTANCE outside every box).

    A sample inside several boxes goes to the smallest box, ties by the highest score (`tie="smallest"`),
    or to the highest score, ties by the smallest box (`tie="score"`); boxes hold samples up to
    SAMPLE_TOL_M outside their faces. This is the box backend's half of the point protocol; a voxel map
    gives each sample its voxel's instance instead.
    """
    points = np.asarray(points, float)
    out = np.full(len(points), NO_INSTANCE, np.int64)
    if not len(boxes) or not len(points):
        return out
    volume = np.prod(boxes.size, axis=1)
    # assign the losers first so the winner of every tie writes last
    keys = (boxes.score, -volume) if tie == "smallest" else (-volume, boxes.score)
    order = np.lexsort(keys)
    tree = cKDTree(points)
    radius = 0.5 * np.linalg.norm(boxes.size, axis=1) + 2 * SAMPLE_TOL_M
    for i in order.tolist():
        near = np.asarray(tree.query_ball_point(boxes.centre[i], radius[i]), dtype=np.int64)
        if near.size:
            grown = boxes.size[i] + 2 * SAMPLE_TOL_M
            inside = points_in_box(points[near], boxes.centre[i], grown, boxes.yaw[i])
            out[near[inside]] = boxes.instance[i]
    return out


def sample_instances_in_voxels(
    points: np.ndarray, keys: np.ndarray, instance: np.ndarray, size: float, active: np.ndarray
) -> np.ndarray:
    """(S,) the instance of the voxel each sample falls in (a voxel map's half of the point protocol).

    `keys` (V, 3) integer voxel keys (floor(p / size)) with their `instance` (−1: background or free);
    only instances in `active` count. A sample whose voxel is not in the map (the surface fell into
    the neighbouring voxel) takes the nearest mapped voxel's within one voxel edge; NO_INSTANCE else.
    """
    points = np.asarray(points, float)
    out = np.full(len(points), NO_INSTANCE, np.int64)
    if not len(keys) or not len(points):
        return out
    inst = np.where(np.isin(instance, active), instance, NO_INSTANCE).astype(np.int64)
    codes = pack(np.asarray(keys, np.int64))
    order = np.argsort(codes)
    query = pack(voxel_keys(points, size))
    at = np.minimum(np.searchsorted(codes[order], query), len(codes) - 1)
    found = codes[order][at] == query
    out[found] = inst[order][at][found]
    if (~found).any():
        dist, near = cKDTree(voxel_centres(keys, size)).query(points[~found], distance_upper_bound=size)
        ok = np.isfinite(dist)
        out[np.flatnonzero(~found)[ok]] = inst[near[ok]]
    return out


def _rows(ids: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Row of each id in `table` (unique ids), −1 where absent."""
    ids, table = np.asarray(ids, np.int64), np.asarray(table, np.int64)
    order = np.argsort(table)
    at = np.searchsorted(table[order], ids)
    at = np.minimum(at, max(len(table) - 1, 0))
    found = table[order][at] == ids if len(table) else np.zeros(len(ids), bool)
    return np.where(found, order[at] if len(table) else -1, -1)


def mask_overlaps(
    sample_pred: np.ndarray, sample_gt: np.ndarray, n_pred: int, n_gt: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, G) intersections and the (P,), (G,) mask sizes of per-sample rows (−1: none) over samples."""
    key = (np.asarray(sample_pred) + 1) * (n_gt + 1) + (np.asarray(sample_gt) + 1)
    joint = np.bincount(key, minlength=(n_pred + 1) * (n_gt + 1)).reshape(n_pred + 1, n_gt + 1)
    return joint[1:, 1:], joint[1:].sum(axis=1), joint[:, 1:].sum(axis=0)


def point_level(
    sample_pred: np.ndarray,
    sample_gt: np.ndarray,
    pred: MapObjects,
    truth: TruthObjects,
    named: np.ndarray,
) -> tuple[dict, dict]:
    """ScanNet instance AP over surface samples: `sample_pred` the predicted instance of each sample
    (NO_INSTANCE: none), `sample_gt` its true instance (0: not an object). Returns the averages and the
    per-class rows."""
    p_rows, g_rows = _rows(sample_pred, pred.instance), _rows(sample_gt, truth.instance)
    inter, p_size, g_size = mask_overlaps(p_rows, g_rows, len(pred), len(truth))
    union = p_size[:, None] + g_size[None, :] - inter
    iou = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    on_ignored = inter[:, ~truth.counted].sum(axis=1) / np.maximum(p_size, 1)
    allowed = named[:, None] & (pred.label[:, None] == truth.label[None, :]) & truth.counted[None, :]
    n_gt = count_labels(truth.label[truth.counted])
    classes = sorted(n_gt)
    aps: dict[float, dict[str, float | None]] = {}
    for thr in sorted({*BOX_IOUS, *POINT_IOUS}):
        m = match_by_score(np.where(allowed, iou, 0.0), pred.score, np.zeros(len(truth), bool), thr)
        tp = m >= 0
        fp = named & ~tp & ~(on_ignored > thr)
        aps[thr] = scored_ap(classes, pred.label, pred.score, tp, fp, n_gt)
    per_class = {
        c: {
            "point_ap_25": aps[0.25][c],
            "point_ap_50": aps[0.5][c],
            "point_ap": mean_of([aps[t][c] for t in POINT_IOUS]),
        }
        for c in classes
    }
    out = {
        "ap_25": mean_of(list(aps[0.25].values())),
        "ap_50": mean_of(list(aps[0.5].values())),
        "ap": mean_of([mean_of(list(aps[t].values())) for t in POINT_IOUS]) if classes else None,
        "samples": len(sample_gt),
        "samples_assigned": int((p_rows >= 0).sum()),
        "object_samples": int((np.asarray(sample_gt) > 0).sum()),
    }
    return out, per_class
