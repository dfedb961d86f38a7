"""`semmap eval places`: how fast and how well each pan policy categorizes the places it passes through.

Input: per policy, the trace of an online run (per path step: time, distance, the place the robot is
in, its true category, the predicted one, −1 before any evidence). A *visit* is a maximal run of steps
in one place. Metrics (keys in docs/places.md):

- `final_accuracy`: share of visits whose prediction at the visit's last step is right;
- `mean_accuracy`: share of all steps (inside a place) whose current prediction is right;
- `time_to_correct_s`, `distance_to_correct_m`: over the first visit of each place, the median time
  (distance) from entering it to the first correct prediction of that place that stays correct until
  the visit ends — negative when the place was already right before the robot came in (seen through a
  door); a visit that never gets there counts as infinite (reported as null when that is the median);
  `never_correct` is the share of those first visits.

The traces are an artifact (OUT/places_sim/traces.parquet of `semmap places simulate`, the simulator
being the method under test): eval/ reads them and takes the truth, each room's category, from the
simulated scan's gt/layout.json, whose room order the traces' place indices follow.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from eval.report import Report, default_out
from pipelines.draw import Key, legend
from pipelines.errors import BadInputError
from pipelines.io.artifacts import read_manifest
from pipelines.io.config import resolve_config
from pipelines.io.inputs import SCAN, Input
from pipelines.io.tables.gt import LAYOUT_JSON
from pipelines.io.tables.places import SIM_STAGE_DIR, TRACES, read_traces

TASK = "places"
INPUTS = (Input(SIM_STAGE_DIR), Input(SCAN))  # PRED's traces, then the simulated scan holding gt/
Trace = Mapping[str, np.ndarray]
HEADLINE = ("final_accuracy", "mean_accuracy", "time_to_correct_s", "distance_to_correct_m")


def visits(place: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) step ranges of the maximal runs of one place (steps outside any place, −1, skipped)."""
    out, start = [], 0
    for k in range(1, len(place) + 1):
        if k == len(place) or place[k] != place[start]:
            if place[start] >= 0:
                out.append((start, k))
            start = k
    return out


def settle_index(correct: np.ndarray) -> int | None:
    """First index from which every entry is true, None if the last one is false."""
    if not len(correct) or not correct[-1]:
        return None
    wrong = np.flatnonzero(~correct)
    return int(wrong[-1] + 1) if len(wrong) else 0


def first_visit_settling(trace: Trace) -> list[tuple[float, float]]:
    """(time, distance) from entering to settling on the right category, per place's first visit."""
    t, dist, place = trace["t"], trace["distance"], trace["place"]
    out, seen = [], set()
    for a, b in visits(place):
        p = int(place[a])
        if p in seen:
            continue
        seen.add(p)
        k = settle_index(trace["pred_all"][:b, p] == trace["place_true"][p])
        out.append((np.inf, np.inf) if k is None else (t[k] - t[a], dist[k] - dist[a]))
    return out


def policy_metrics(trace: Trace) -> dict[str, float]:
    """The metrics of one policy's trace."""
    place = trace["place"]
    correct = trace["pred"] == trace["true"]
    vis = visits(place)
    settle = first_visit_settling(trace)
    times = np.array([s[0] for s in settle])
    dists = np.array([s[1] for s in settle])
    return {
        "final_accuracy": float(np.mean([correct[b - 1] for _, b in vis])) if vis else float("nan"),
        "mean_accuracy": float(np.mean(correct[place >= 0])) if np.any(place >= 0) else float("nan"),
        "time_to_correct_s": float(np.median(times)) if len(times) else float("nan"),
        "distance_to_correct_m": float(np.median(dists)) if len(dists) else float("nan"),
        "never_correct": float(np.mean(~np.isfinite(times))) if len(times) else float("nan"),
        "visits": len(vis),
        "places_visited": len(settle),
        "duration_s": float(trace["t"][-1] - trace["t"][0]) if len(trace["t"]) else 0.0,
    }


def prediction_dir(pred: Path) -> Path:
    """The places_sim stage folder of PRED: PRED itself when it holds the traces, else PRED/places_sim."""
    pred = Path(pred)
    return pred if TRACES.path(pred).is_file() or pred.name == SIM_STAGE_DIR else pred / SIM_STAGE_DIR


def room_categories(gt: Path) -> list[str]:
    """The true category of each room of GT/gt/layout.json, in the file's order (the traces' `place`)."""
    layout = LAYOUT_JSON.read(gt, missing="missing (the truth of the places simulation, a synthetic scan's)")
    try:
        return [str(r["category"]) for r in layout["rooms"]]
    except (KeyError, TypeError) as exc:
        raise BadInputError(
            LAYOUT_JSON.path(gt), f"not a semmap layout ({type(exc).__name__}: {exc})"
        ) from None


def with_truth(trace: Mapping[str, np.ndarray], truth: list[str], path: Path) -> dict[str, np.ndarray]:
    """A read trace with category indices for the metrics: `pred`, `pred_all` (−1: none), the current
    room's `true` (−1 outside) and every room's `place_true`; BadInputError naming the traces when they
    hold another number of rooms than the truth."""
    place, rooms = trace["place"], trace["pred_all"].shape[1]
    if rooms != len(truth) or (len(place) and place.max() >= len(truth)):
        raise BadInputError(path, f"traces of {rooms} rooms, the truth has {len(truth)} (another scan?)")
    names = list(dict.fromkeys([*truth, *(n for n in trace["pred_all"].ravel() if n is not None)]))
    index = {n: i for i, n in enumerate(names)} | {None: -1}
    place_true = np.array([index[n] for n in truth], np.int64)
    return {
        **trace,
        "pred": np.array([index[n] for n in trace["pred"]], np.int64),
        "pred_all": np.vectorize(index.__getitem__, otypes=[np.int64])(trace["pred_all"]),
        "true": np.where(place >= 0, place_true[np.maximum(place, 0)], -1),
        "place_true": place_true,
    }


def evaluate(pred: Path, gt: Path, config: Mapping[str, Any] | None = None) -> Report:
    """The report of each policy's trace in PRED (a `semmap places simulate` output: OUT or
    OUT/places_sim) against the rooms of GT/gt/layout.json, one section of metrics per policy, to go into
    OUT/eval/places/. No configuration: the simulation's keys are the stage's (`config` must be empty)."""
    resolve_config({}, values=config)
    folder = prediction_dir(pred)
    path = TRACES.path(folder)
    named = read_traces(folder, missing="missing (is PRED a `semmap places simulate` output folder?)")
    truth = room_categories(Path(gt))
    traces = {name: with_truth(tr, truth, path) for name, tr in named.items()}
    sim = (read_manifest(folder) or {}).get("config", {})
    return Report(
        task=TASK,
        metrics={name: policy_metrics(tr) for name, tr in traces.items()},
        headline=tuple(f"{p}.{k}" for p in traces for k in HEADLINE),
        out=default_out(folder.parent, TASK),
        matches=traces,
        figures={"timeline": lambda: plot(traces)},
        notes=f"Traces `{path}` (knowledge base `{sim.get('kb')}`, detector seed {sim.get('seed')}) "
        f"against the rooms of `{gt}`.",
        read=(path, LAYOUT_JSON.path(Path(gt))),
    )


def accuracy_over_time(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """Time and the running share of correct steps so far (the curve of the plot)."""
    inside = trace["place"] >= 0
    correct = (trace["pred"] == trace["true"]) & inside
    n = np.maximum(np.cumsum(inside), 1)
    return trace["t"], np.cumsum(correct) / n


def plot(traces: Mapping[str, Trace]) -> Figure:
    """Per policy: whether the current place is right over time, and the running mean accuracy."""
    fig = Figure(figsize=(8, 1.2 + 1.0 * len(traces)))
    axes = fig.subplots(len(traces) + 1, 1, sharex=True)
    for ax, (name, tr) in zip(axes[:-1], traces.items(), strict=False):
        inside = tr["place"] >= 0
        ok = (tr["pred"] == tr["true"]) & inside
        ax.fill_between(tr["t"], 0, ok.astype(float), step="post", color="tab:green", alpha=0.6, lw=0)
        ax.fill_between(
            tr["t"], 0, (inside & ~ok).astype(float), step="post", color="tab:red", alpha=0.4, lw=0
        )
        for a, _ in visits(tr["place"]):
            ax.axvline(tr["t"][a], color="k", lw=0.5)
        ax.set_yticks([])
        ax.set_ylabel(name, rotation=0, ha="right", va="center")
    for name, tr in traces.items():
        axes[-1].plot(*accuracy_over_time(tr), label=name)
    axes[-1].set_ylabel("mean acc.")
    axes[-1].set_xlabel("time (s)")
    axes[-1].legend(fontsize=7, ncol=len(traces), title="policy", title_fontsize=7)
    legend(axes[0], [Key("current place right", "patch", {"fc": "tab:green", "alpha": 0.6}),
                     Key("current place wrong", "patch", {"fc": "tab:red", "alpha": 0.4}),
                     Key("entering a place", "line", {"color": "k", "lw": 0.5})])  # fmt: skip
    fig.suptitle("the current place's category over time, per pan policy")
    fig.tight_layout()
    return fig
