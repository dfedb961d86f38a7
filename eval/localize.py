"""`semmap eval localize`: pose errors of `semmap localize query` against the queries' true poses.

Truth: GT/gt/trajectory.parquet when present (synth: exact poses), else GT/frames.parquet T_world_cam
(7-Scenes: KinectFusion poses). Rotations are projected onto SO(3) first (the 7-Scenes matrices are
not exactly orthonormal, which would add about 1° to every error). A query not localized counts as a
failure at every threshold and as an infinite error in the medians (null when more than half failed).
Keys (stable, read by cron jobs and dashboards): docs/localize.md.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.figure import Figure

from eval.report import Report, default_out
from pipelines.core.se3 import project_to_so3
from pipelines.draw import Key, legend
from pipelines.io.config import resolve_config
from pipelines.io.inputs import SCAN, Input
from pipelines.io.tables import Table
from pipelines.io.tables import gt as gt_files
from pipelines.io.tables import localize as localize_files
from pipelines.io.tables import scan as scan_files

TASK = "localize"
STAGE_DIR, POSES = localize_files.QUERY_DIR, localize_files.POSES
INPUTS = (Input(STAGE_DIR), Input(SCAN))  # PRED, then the scan of the true poses
TRAJECTORY, FRAMES = gt_files.TRAJECTORY, scan_files.FRAMES
# (translation m, rotation deg, key)
THRESHOLDS = (
    (0.01, 1.0, "recall_1cm_1deg"),
    (0.02, 2.0, "recall_2cm_2deg"),
    (0.05, 5.0, "recall_5cm_5deg"),
    (0.10, 10.0, "recall_10cm_10deg"),
    (0.25, 2.0, "recall_25cm_2deg"),
    (0.50, 5.0, "recall_50cm_5deg"),
    (5.0, 10.0, "recall_5m_10deg"),
)
HEADLINE_KEYS = (
    "median_t_m", "median_r_deg", "recall_1cm_1deg", "recall_5cm_5deg", "recall_10cm_10deg",
    "localized_rate", "time_median_s", "match_time_median_s", "queries", "matched_to_gt",
)  # fmt: skip


def prediction_dir(pred: Path) -> Path:
    """PRED/localize, or PRED itself when it is that folder."""
    return pred if POSES.path(pred).is_file() or pred.name == STAGE_DIR else pred / STAGE_DIR


def load_prediction(pred: Path) -> dict[str, np.ndarray]:
    """The query poses of PRED (its poses.parquet, read through the table's contract)."""
    t = POSES.read(prediction_dir(pred), missing="missing (not a `semmap localize query` output)")
    poses = t.column("T_world_cam").to_pylist()
    localized = np.asarray(t.column("localized").to_pylist(), bool)
    T = np.full((len(poses), 4, 4), np.nan)
    for i, p in enumerate(poses):
        if localized[i] and p is not None:
            T[i] = np.asarray(p, float).reshape(4, 4)
    return {
        "frame": np.asarray(t.column("frame").to_pylist(), np.int64),
        "localized": localized & np.isfinite(T).all(axis=(1, 2)),
        "T": T,
        "time_s": np.asarray(t.column("time_s").to_pylist(), float),
        "time_match_s": np.asarray(t.column("time_match_s").to_pylist(), float),
    }


def truth_table(gt: Path) -> Table:
    """The table of the true poses: GT/gt/trajectory.parquet when present, else GT/frames.parquet."""
    return TRAJECTORY if TRAJECTORY.path(gt).is_file() else FRAMES


def truth_path(gt: Path) -> Path:
    """The file of `truth_table` (the report records what it read)."""
    return truth_table(gt).path(gt)


def load_truth(gt: Path) -> dict[int, np.ndarray]:
    """frame id → true T_world_cam."""
    t = truth_table(gt).read(gt, ["frame", "T_world_cam"], missing="missing (GT must be a scan folder)")
    out = {}
    for f, p in zip(t.column("frame").to_pylist(), t.column("T_world_cam").to_pylist(), strict=True):
        if p is not None:
            T = np.asarray(p, float).reshape(4, 4)
            if np.isfinite(T).all():
                T[:3, :3] = project_to_so3(T[:3, :3])
                out[int(f)] = T
    return out


def pose_errors(T_pred: np.ndarray, T_gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) errors of (N, 4, 4) poses; inf where T_pred is NaN."""
    dt = np.linalg.norm(T_pred[:, :3, 3] - T_gt[:, :3, 3], axis=1)
    R = np.einsum("nji,njk->nik", T_pred[:, :3, :3], T_gt[:, :3, :3])
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)
    dr = np.degrees(np.arccos(cos))
    bad = ~np.isfinite(T_pred).all(axis=(1, 2))
    return np.where(bad, np.inf, dt), np.where(bad, np.inf, dr)


def score(pred: dict[str, np.ndarray], truth: dict[int, np.ndarray]) -> tuple[dict, np.ndarray, np.ndarray]:
    """The metrics (see the module docstring), and the translation and rotation error of each query that
    has a true pose (inf: not localized)."""
    has_gt = np.array([int(f) in truth for f in pred["frame"]], bool)
    n = int(has_gt.sum())
    T_pred = pred["T"][has_gt]
    T_gt = np.stack([truth[int(f)] for f in pred["frame"][has_gt]]) if n else np.zeros((0, 4, 4))
    dt, dr = pose_errors(T_pred, T_gt)
    loc = np.isfinite(dt)
    report: dict = {
        "queries": len(pred["frame"]),
        "matched_to_gt": n,
        "localized": int(pred["localized"].sum()),
        "localized_rate": _ratio(pred["localized"].sum(), len(pred["frame"])),
        "median_t_m": _median(dt),
        "median_r_deg": _median(dr),
        "localized_median_t_m": _median(dt[loc]),
        "localized_median_r_deg": _median(dr[loc]),
    }
    for t_m, r_deg, key in THRESHOLDS:
        report[key] = _ratio(((dt <= t_m) & (dr <= r_deg)).sum(), n)
    total, match = pred["time_s"], pred["time_match_s"]
    report.update({
        "time_median_s": _median(total), "time_p90_s": _quantile(total, 0.9),
        "match_time_median_s": _median(match), "match_time_p90_s": _quantile(match, 0.9),
        "match_time_share": _ratio(match.sum(), total.sum()),
    })  # fmt: skip
    return report, dt, dr


def _ratio(a: float, b: float) -> float:
    return float(a) / b if b else float("nan")


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else float("nan")


def _quantile(x: np.ndarray, q: float) -> float:
    return float(np.quantile(x, q)) if len(x) else float("nan")


_CURVE, _MARK = "tab:blue", "0.4"
_MARKED = "recall_5cm_5deg"  # the recall key whose thresholds the plot marks


def plot_cumulative(dt: np.ndarray, dr: np.ndarray) -> Figure:
    """Share of queries (failures included) within each translation and rotation error, with the
    thresholds of the headline recall key marked."""
    fig = Figure(figsize=(9, 3.5))
    n = max(len(dt), 1)
    t_mark, r_mark, key = next(t for t in THRESHOLDS if t[2] == _MARKED)
    panels = ((fig.add_subplot(121), dt * 100, "translation error (cm)", 50.0, 100 * t_mark),
              (fig.add_subplot(122), dr, "rotation error (deg)", 10.0, r_mark))  # fmt: skip
    for ax, err, label, top, mark in panels:
        x = np.sort(err[np.isfinite(err)])
        ax.step(np.concatenate([[0], x]), np.arange(len(x) + 1) / n, where="post", color=_CURVE)
        ax.axvline(mark, color=_MARK, ls="--", lw=0.8)
        ax.set_xlim(0, top)
        ax.set_ylim(0, 1)
        ax.set_xlabel(label)
        ax.set_ylabel("share of queries")
        ax.grid(alpha=0.3)
    keys = [Key(f"share of {len(dt)} queries (failures included)", "line", {"color": _CURVE}),
            Key(f"threshold of {key}", "line", {"color": _MARK, "ls": "--", "lw": 0.8})]  # fmt: skip
    legend(ax, keys, inside="lower right")
    fig.tight_layout()
    return fig


def evaluate(pred: Path, gt: Path, config: dict | None = None) -> Report:
    """PRED's query poses (a `semmap localize query` output: OUT or OUT/localize) against the poses of the
    query scan GT, to go into OUT/eval/localize/. No configuration: the thresholds name the report keys
    (`config` must be empty)."""
    resolve_config({}, values=config)
    folder = prediction_dir(Path(pred))
    report, dt, dr = score(load_prediction(pred), load_truth(Path(gt)))
    return Report(
        task=TASK,
        metrics=report,
        headline=HEADLINE_KEYS,
        out=default_out(folder.parent, TASK),
        matches={"t_error_m": dt, "r_error_deg": dr},
        figures={"cumulative_errors": lambda: plot_cumulative(dt, dr)},
        notes=f"Prediction `{pred}` against the poses of `{gt}`; not-localized queries count as failures.",
        read=(POSES.path(folder), truth_path(Path(gt))),
    )
