"""`semmap eval floorplan`: floor plan metrics against gt/floorplan.json (keys: docs/floorplan.md).

- Walls, doors and windows are vertical quads (a 2D segment and a z range). A prediction and a truth are
  eligible when parallel within 5° and the prediction's midpoint lies within 0.2 m of the truth's line;
  eligible pairs are matched one to one (Hungarian, maximizing IoU) and scored by the IoU of the two
  rectangles in the truth's wall plane; precision, recall and F1 at IoU 0.25 and 0.5 (SpatialLM,
  SceneScript). Doors match doors and windows windows. A true wall's quad spans z from its bottom (the
  lowest floor_z of the rooms it separates) to its height. Door-less passages (archways) are scored
  in the doors class: the method sees a hole from the floor up and cannot tell it from an open door
  without a leaf (no synthetic door has one).
- Rooms: polygons matched one to one by IoU (> 0.5), precision/recall/F1; at matched rooms, corners
  within 0.2 m (and their angles within 5°) are true positives (Structured3D / MonteFloor in metres).
- Thickness MAE over matched walls whose thickness was observed (both faces seen), azimuth and offset
  errors of matched walls, and the mean NEES of the walls' (φ, d) face estimates against the true face
  (χ²₂: expected 2), with d measured from the true wall's midpoint (origin-free).

Per-item matches (matches.parquet, `match_rows`): each matched pair of walls, doors, windows and rooms
with its IoU and distance, and the unmatched predictions (`fp`) and truths (`fn`) of each element.

A metric with nothing to measure is None (eval/metrics.py): precision without predicted elements, recall
without true ones, F1 when either is None, `iou_mean` without matches, the wall errors without matches.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure
from scipy.optimize import linear_sum_assignment
from shapely.geometry import Polygon

from eval.metrics import mean_of, prf
from eval.report import Report, default_out
from pipelines.core.plane_space import azimuth_difference, shift_pps_origin
from pipelines.draw import Key, legend
from pipelines.errors import BadInputError
from pipelines.io.config import Param, resolve_config
from pipelines.io.inputs import SCAN, Input
from pipelines.io.tables import Table
from pipelines.io.tables import floorplan as plan_files
from pipelines.io.tables import gt as gt_files
from pipelines.io.tables.reports import MATCHES

MAX_ANGLE_DEG = 5.0
MAX_DIST_M = 0.2
IOU_THRESHOLDS = (0.25, 0.5)
ROOM_IOU = 0.5
CORNER_DIST_M = 0.2
CORNER_ANGLE_DEG = 5.0
NEES_DOF = 2
GT_FLOORPLAN = gt_files.FLOORPLAN_JSON.name
TASK = "floorplan"
STAGE_DIR = plan_files.STAGE_DIR  # `semmap floorplan SCAN OUT` writes OUT/floorplan/
INPUTS = (Input(STAGE_DIR), Input(SCAN))  # PRED, then the scan holding gt/
TABLES = (plan_files.WALLS.name, plan_files.OPENINGS.name, plan_files.ROOMS.name)
# The matching tolerances `semmap eval floorplan --set` changes (the IoU thresholds name report keys).
CONFIG: dict[str, Param] = {
    "max_angle_deg": Param(
        MAX_ANGLE_DEG,
        "a predicted and a true quad (wall, door, window) match only when parallel within this (deg)",
    ),
    "max_dist_m": Param(MAX_DIST_M, "... and the predicted midpoint lies within this of the true line (m)"),
    "room_iou": Param(ROOM_IOU, "rooms match above this polygon IoU"),
    "corner_dist_m": Param(CORNER_DIST_M, "corners of matched rooms are correct within this distance (m)"),
    "corner_angle_deg": Param(CORNER_ANGLE_DEG, "correct corners' angles are correct within this (deg)"),
}
# The report keys a summary table shows (the CLI's table, the benchmark's accuracy rows).
HEADLINE_KEYS = (
    "walls.f1_25",
    "walls.f1_50",
    "doors.f1_50",
    "windows.f1_50",
    "rooms.f1",
    "corners.f1",
    "thickness_mae_m",
    "azimuth_error_deg",
    "offset_error_m",
    "nees_mean",
)


@dataclass
class Quad:
    """A vertical rectangle: 2D segment start → end and z range; `kind` for openings; extra per element."""

    start: np.ndarray
    end: np.ndarray
    z0: float
    z1: float
    kind: str = "wall"
    thickness: float = float("nan")
    thickness_observed: bool = True
    pps: np.ndarray | None = None
    pps_cov: np.ndarray | None = None

    @property
    def direction(self) -> np.ndarray:
        d = self.end - self.start
        return d / max(float(np.linalg.norm(d)), 1e-12)


@dataclass
class Plan:
    walls: list[Quad]
    openings: list[Quad]
    rooms: list[np.ndarray]


# --- loading -------------------------------------------------------------------------------------------


def load_ground_truth(scan: Path) -> Plan:
    """Walls, openings and rooms of gt/floorplan.json (the layout format, docs/ground-truth.md).

    A wall's quad rises from its bottom (the lowest `floor_z` of the rooms it names; 0 in files without
    `rooms` or `floor_z`) to its height; passages become doors (the module docstring)."""
    path = Path(scan) / GT_FLOORPLAN
    try:
        data = json.loads(path.read_text())
        floors = {r["id"]: float(r.get("floor_z", 0.0)) for r in data["rooms"]}
        walls, openings = [], []
        for w in data["walls"]:
            a, b = np.asarray(w["start"], float), np.asarray(w["end"], float)
            bottom = min((floors[i] for i in w.get("rooms", []) if i in floors), default=0.0)
            walls.append(Quad(a, b, bottom, float(w["height"]), thickness=float(w["thickness"])))
            u = (b - a) / np.linalg.norm(b - a)
            for o in w.get("openings", []):
                s0, s1 = o["along"]
                kind = "door" if o["kind"] in gt_files.PASSABLE_KINDS else o["kind"]
                openings.append(Quad(a + u * s0, a + u * s1, float(o["z"][0]), float(o["z"][1]), kind))
        rooms = [np.asarray(r["polygon"], float) for r in data["rooms"]]
    except FileNotFoundError:
        raise BadInputError(path, "missing (the ground-truth scan needs gt/floorplan.json)") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(path, f"not a valid floor plan ({type(exc).__name__}: {exc})") from None
    return Plan(walls, openings, rooms)


def _read(table: Table, folder: Path, columns: list[str]) -> dict:
    """`columns` of a floor plan table of `folder`, through its contract (the one error shape: a line
    naming the file, exit 2, for a missing or unreadable file, missing columns or wrong types)."""
    return (
        table.read(
            folder,
            columns,
            missing="missing (is PRED a `semmap floorplan` output folder?)",
            unreadable="unreadable floor plan table",
        )
        .select(columns)
        .to_pydict()
    )


def prediction_dir(pred: Path) -> Path:
    """The floorplan stage folder of PRED: PRED/floorplan when it holds the tables, else PRED."""
    pred = Path(pred)
    return pred / STAGE_DIR if plan_files.WALLS.path(pred / STAGE_DIR).exists() else pred


def load_prediction(pred: Path) -> Plan:
    """walls/openings/rooms.parquet of a floorplan stage folder (PRED or PRED/floorplan)."""
    d = prediction_dir(pred)
    w = _read(
        plan_files.WALLS,
        d,
        ["start", "end", "z_min", "z_max", "thickness_m", "thickness_observed", "pps", "pps_cov"],
    )
    walls = [
        Quad(
            np.asarray(s),
            np.asarray(e),
            z0,
            z1,
            thickness=t,
            thickness_observed=bool(ob),
            pps=np.asarray(p),
            pps_cov=np.asarray(c).reshape(3, 3),
        )
        for s, e, z0, z1, t, ob, p, c in zip(*w.values(), strict=True)
    ]
    o = _read(plan_files.OPENINGS, d, ["start", "end", "z_min", "z_max", "kind"])
    openings = [
        Quad(np.asarray(s), np.asarray(e), z0, z1, k) for s, e, z0, z1, k in zip(*o.values(), strict=True)
    ]
    r = _read(plan_files.ROOMS, d, ["polygon"])
    return Plan(walls, openings, [np.asarray(p, float) for p in r["polygon"]])


# --- quads ---------------------------------------------------------------------------------------------


def quad_distance(p: Quad, g: Quad) -> float:
    """Distance (m) of p's midpoint from g's line: the matching distance of two quads."""
    mid = 0.5 * (p.start + p.end) - g.start
    return float(abs(mid[0] * g.direction[1] - mid[1] * g.direction[0]))


def quad_eligible(
    p: Quad, g: Quad, max_angle_deg: float = MAX_ANGLE_DEG, max_dist_m: float = MAX_DIST_M
) -> bool:
    """Parallel within max_angle (undirected) and p's midpoint within max_dist of g's line."""
    cross = abs(p.direction[0] * g.direction[1] - p.direction[1] * g.direction[0])
    if cross > np.sin(np.radians(max_angle_deg)):
        return False
    return quad_distance(p, g) <= max_dist_m


def quad_iou(p: Quad, g: Quad) -> float:
    """IoU of the two rectangles in g's wall plane (p projected onto it)."""
    u = g.direction
    a = np.sort([(p.start - g.start) @ u, (p.end - g.start) @ u])
    b = (0.0, float(np.linalg.norm(g.end - g.start)))
    w = max(0.0, min(a[1], b[1]) - max(a[0], b[0]))
    h = max(0.0, min(p.z1, g.z1) - max(p.z0, g.z0))
    inter = w * h
    union = (a[1] - a[0]) * (p.z1 - p.z0) + (b[1] - b[0]) * (g.z1 - g.z0) - inter
    return float(inter / union) if union > 0 else 0.0


def match_quads(
    pred: list[Quad], gt: list[Quad], max_angle_deg: float = MAX_ANGLE_DEG, max_dist_m: float = MAX_DIST_M
) -> list[tuple[int, int, float]]:
    """One-to-one (pred, gt, IoU) matches of eligible pairs, maximizing the total IoU."""
    if not pred or not gt:
        return []
    iou = np.zeros((len(pred), len(gt)))
    for i, p in enumerate(pred):
        for j, g in enumerate(gt):
            if quad_eligible(p, g, max_angle_deg, max_dist_m):
                iou[i, j] = quad_iou(p, g)
    rows, cols = linear_sum_assignment(-iou)
    return [(int(i), int(j), float(iou[i, j])) for i, j in zip(rows, cols, strict=True) if iou[i, j] > 0]


def counts_prf(tp: int, n_pred: int, n_gt: int) -> dict[str, float | None]:
    """metrics.prf of `tp` matches among n_pred predicted and n_gt true elements."""
    return prf(tp, n_pred - tp, n_gt - tp)


def quad_metrics(
    pred: list[Quad], gt: list[Quad], max_angle_deg: float = MAX_ANGLE_DEG, max_dist_m: float = MAX_DIST_M
) -> tuple[dict, list[tuple[int, int, float]]]:
    """n_pred, n_gt, IoU of matches, precision/recall/F1 at each IoU threshold."""
    matches = match_quads(pred, gt, max_angle_deg, max_dist_m)
    out: dict = {
        "n_pred": len(pred),
        "n_gt": len(gt),
        "iou_mean": mean_of([m[2] for m in matches]),
    }
    for thr in IOU_THRESHOLDS:
        tag = f"{round(thr * 100):d}"
        s = counts_prf(sum(m[2] >= thr for m in matches), len(pred), len(gt))
        out.update({f"precision_{tag}": s["precision"], f"recall_{tag}": s["recall"], f"f1_{tag}": s["f1"]})
    return out, matches


# --- rooms ---------------------------------------------------------------------------------------------


def _interior_angles(poly: np.ndarray) -> np.ndarray:
    prev, nxt = np.roll(poly, 1, axis=0) - poly, np.roll(poly, -1, axis=0) - poly
    cos = np.einsum("ij,ij->i", prev, nxt) / (np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def room_metrics(
    pred: list[np.ndarray],
    gt: list[np.ndarray],
    room_iou: float = ROOM_IOU,
    corner_dist_m: float = CORNER_DIST_M,
    corner_angle_deg: float = CORNER_ANGLE_DEG,
) -> dict:
    """Room, corner and angle precision/recall/F1 (module docstring), and the (pred, gt, IoU) room matches."""
    P = [Polygon(p).buffer(0) for p in pred]
    G = [Polygon(g).buffer(0) for g in gt]
    iou = np.zeros((len(P), len(G)))
    for i, p in enumerate(P):
        for j, g in enumerate(G):
            inter = p.intersection(g).area
            iou[i, j] = inter / (p.area + g.area - inter) if inter > 0 else 0.0
    matches = []
    if len(P) and len(G):
        rows, cols = linear_sum_assignment(-iou)
        matches = [(i, j) for i, j in zip(rows, cols, strict=True) if iou[i, j] > room_iou]
    corner_tp = angle_tp = 0
    for i, j in matches:
        d = np.linalg.norm(pred[i][:, None, :] - gt[j][None, :, :], axis=2)
        r, c = linear_sum_assignment(d)
        ok = d[r, c] <= corner_dist_m
        corner_tp += int(ok.sum())
        ang = np.abs(_interior_angles(pred[i])[r] - _interior_angles(gt[j])[c])
        angle_tp += int((ok & (ang <= corner_angle_deg)).sum())
    n_pc, n_gc = sum(len(p) for p in pred), sum(len(g) for g in gt)
    rooms = {
        "n_pred": len(P),
        "n_gt": len(G),
        **counts_prf(len(matches), len(P), len(G)),
        "iou_mean": mean_of([iou[i, j] for i, j in matches]),
    }
    return {
        "rooms": rooms,
        "corners": {"n_pred": n_pc, "n_gt": n_gc, **counts_prf(corner_tp, n_pc, n_gc)},
        "angles": counts_prf(angle_tp, n_pc, n_gc),
    }, [(i, j, float(iou[i, j])) for i, j in matches]


# --- walls: thickness, pose errors, calibration ------------------------------------------------------


def wall_errors(pred: list[Quad], gt: list[Quad], matches: list[tuple[int, int, float]]) -> dict:
    """Thickness MAE, azimuth/offset errors and (φ, d) NEES of the matched walls."""
    th_obs, th_all, az, off, nees = [], [], [], [], []
    for i, j, _ in matches:
        p, g = pred[i], gt[j]
        err = abs(p.thickness - g.thickness)
        th_all.append(err)
        if p.thickness_observed:
            th_obs.append(err)
        cross = p.direction[0] * g.direction[1] - p.direction[1] * g.direction[0]
        az.append(np.degrees(np.arcsin(min(abs(cross), 1.0))))
        n_p = np.array([-p.direction[1], p.direction[0]])
        off.append(abs(n_p @ (0.5 * (g.start + g.end) - p.start)))
        if p.pps is not None and p.pps_cov is not None:
            # offsets measured from the true wall's midpoint m (on its centreline, where the true face
            # lies thickness/2 away): the NEES then does not depend on where the world origin is
            n_face = np.array([np.cos(p.pps[1]), np.sin(p.pps[1])])
            n_g = np.array([-g.direction[1], g.direction[0]])
            n_g = n_g if n_g @ n_face >= 0 else -n_g
            m = 0.5 * (g.start + g.end)
            pps_m, J = shift_pps_origin(p.pps, np.array([m[0], m[1], 0.0]))
            delta = np.array(
                [azimuth_difference(p.pps[1], np.arctan2(n_g[1], n_g[0])), pps_m[2] - g.thickness / 2]
            )
            S = (J @ p.pps_cov @ J.T)[1:, 1:]
            if np.linalg.det(S) > 0:
                nees.append(float(delta @ np.linalg.solve(S, delta)))

    nees_mean = mean_of(nees)
    return {
        "thickness_mae_m": mean_of(th_obs),
        "thickness_mae_all_m": mean_of(th_all),
        "thickness_observed_fraction": len(th_obs) / len(th_all) if th_all else None,
        "azimuth_error_deg": mean_of(az),
        "offset_error_m": mean_of(off),
        "nees_mean": nees_mean,
        "nees_median": float(np.median(nees)) if nees else None,
        "nees_expected": float(NEES_DOF),
        "nees_ratio": None if nees_mean is None else nees_mean / NEES_DOF,
        "nees_count": len(nees),
    }


def match_rows(
    element: str,
    ids: tuple[list[int], list[int]],
    items: tuple[list, list],
    matches: list[tuple[int, int, float]],
    distance: Callable[[Any, Any], float],
) -> list[dict]:
    """The matches.parquet rows (reports.MATCHES) of one element: each matched (pred, gt, IoU) pair of
    `items` as `matched` with its IoU and `distance`, then the unmatched predictions (`fp`) and truths
    (`fn`); `ids` are the items' rows in PRED's table and their order in gt/floorplan.json."""
    (pred_ids, gt_ids), (pred, gt) = ids, items
    blank = {**dict.fromkeys(MATCHES.schema.names), "element": element}
    rows = [
        {**blank, "pred": pred_ids[i], "truth": gt_ids[j], "iou": iou, "distance_m": distance(pred[i], gt[j]),
         "outcome": "matched"}
        for i, j, iou in matches
    ]  # fmt: skip
    taken_p, taken_g = {m[0] for m in matches}, {m[1] for m in matches}
    rows += [{**blank, "pred": p, "outcome": "fp"} for i, p in enumerate(pred_ids) if i not in taken_p]
    rows += [{**blank, "truth": g, "outcome": "fn"} for j, g in enumerate(gt_ids) if j not in taken_g]
    return rows


def centroid_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) between the centroids of two room polygons: the matching distance of rooms."""
    ca, cb = Polygon(a).buffer(0).centroid, Polygon(b).buffer(0).centroid
    return float(np.hypot(ca.x - cb.x, ca.y - cb.y))


def score(pred: Plan, gt: Plan, config: dict) -> tuple[dict, pa.Table]:
    """The metrics of a predicted plan against the true one (keys documented in docs/floorplan.md) and
    the per-item matches (match_rows); `config`: the resolved keys of CONFIG."""
    c = config
    quads = {"max_angle_deg": c["max_angle_deg"], "max_dist_m": c["max_dist_m"]}
    walls, matches = quad_metrics(pred.walls, gt.walls, **quads)
    report: dict = {"walls": walls}
    every = (list(range(len(pred.walls))), list(range(len(gt.walls))))
    rows = match_rows("wall", every, (pred.walls, gt.walls), matches, quad_distance)
    for kind in ("door", "window"):
        ids = tuple([i for i, o in enumerate(plan.openings) if o.kind == kind] for plan in (pred, gt))
        items = ([pred.openings[i] for i in ids[0]], [gt.openings[j] for j in ids[1]])
        report[f"{kind}s"], found = quad_metrics(*items, **quads)
        rows += match_rows(kind, ids, items, found, quad_distance)
    rooms, room_matches = room_metrics(
        pred.rooms, gt.rooms, c["room_iou"], c["corner_dist_m"], c["corner_angle_deg"]
    )
    report.update(rooms)
    every = (list(range(len(pred.rooms))), list(range(len(gt.rooms))))
    rows += match_rows("room", every, (pred.rooms, gt.rooms), room_matches, centroid_distance)
    report.update(wall_errors(pred.walls, gt.walls, [m for m in matches if m[2] >= IOU_THRESHOLDS[0]]))
    return report, MATCHES.table(rows)


def evaluate(pred: Path, gt: Path, config: dict | None = None) -> Report:
    """PRED's floor plan (a `semmap floorplan` output: OUT or OUT/floorplan) against GT/gt/floorplan.json;
    `config` sets keys of CONFIG (the others keep their defaults). The report goes to OUT/eval/floorplan."""
    cfg = resolve_config(CONFIG, values=config)
    folder = prediction_dir(pred)
    plan, truth = load_prediction(folder), load_ground_truth(gt)
    root = folder.parent if folder.name == STAGE_DIR else folder
    metrics, matches = score(plan, truth, cfg)
    return Report(
        task=TASK,
        metrics=metrics,
        headline=HEADLINE_KEYS,
        out=default_out(root, TASK),
        match_table=matches,
        figures={"overlay": lambda: plot_overlay(plan, truth)},
        notes=f"Prediction `{pred}` against ground truth `{gt}`.",
        read=(*(folder / t for t in TABLES), Path(gt) / GT_FLOORPLAN),
    )


_GT_ROOM, _GT_WALL, _GT_DOOR, _GT_WINDOW = "#eeeeee", "#999999", "#f5c08a", "#a9c8ff"
_ROOM, _WALL, _WALL_DEFAULT, _DOOR, _WINDOW = "#2ca02c", "#d62728", "#ff9896", "#8c4a00", "#0047b3"
OVERLAY_LEGEND = [
    Key("truth: room", "patch", {"fc": _GT_ROOM}),
    Key("truth: wall (width ∝ thickness)", "line", {"color": _GT_WALL, "lw": 4}),
    Key("truth: door", "line", {"color": _GT_DOOR, "lw": 6}),
    Key("truth: window", "line", {"color": _GT_WINDOW, "lw": 6}),
    Key("predicted room", "line", {"color": _ROOM, "lw": 1.0, "ls": "--"}),
    Key("predicted wall, measured thickness", "line", {"color": _WALL, "lw": 1.6}),
    Key("predicted wall, default thickness", "line", {"color": _WALL_DEFAULT, "lw": 1.6}),
    Key("predicted door", "line", {"color": _DOOR, "lw": 3}),
    Key("predicted window", "line", {"color": _WINDOW, "lw": 3}),
]


def plot_overlay(pred: Plan, gt: Plan) -> Figure:
    """Top view of the prediction (colour) over the ground truth (grey): walls, openings, rooms, with
    the legend of every colour."""
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    for g in gt.rooms:
        ax.fill(*np.vstack([g, g[:1]]).T, color=_GT_ROOM, zorder=0)
    for q in gt.walls:
        _plot_quad(ax, q, _GT_WALL, max(q.thickness * 40, 1.0), 1)
    for q in gt.openings:
        _plot_quad(ax, q, _GT_DOOR if q.kind == "door" else _GT_WINDOW, 6, 2)
    for p in pred.rooms:
        ax.plot(*np.vstack([p, p[:1]]).T, color=_ROOM, lw=1.0, ls="--", zorder=3)
    for q in pred.walls:
        _plot_quad(ax, q, _WALL if q.thickness_observed else _WALL_DEFAULT, 1.6, 4, capstyle="projecting")
    for q in pred.openings:
        _plot_quad(ax, q, _DOOR if q.kind == "door" else _WINDOW, 3, 5)
    ax.set_aspect("equal")
    ax.set_title("prediction (colour) over ground truth (grey)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    legend(ax, OVERLAY_LEGEND)
    return fig


def _plot_quad(ax, q: Quad, color: str, lw: float, zorder: int, capstyle: str = "butt") -> None:
    """One wall or opening of the top view, as a thick segment from its start to its end."""
    ax.plot(*np.stack([q.start, q.end]).T, color=color, lw=lw, zorder=zorder, solid_capstyle=capstyle)
