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

The traces come from the place-categorization simulator, which is the method under test: eval/ does not
run it (it imports no method package). `pipelines/runner/places_eval.py` runs the simulation and hands
its traces to `evaluate`; the CLI and the runner call that one function.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from eval.report import Report, default_out
from pipelines.draw import Key, legend

TASK = "places"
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


def evaluate(traces: Mapping[str, Trace], gt: Path, config: Mapping[str, Any]) -> Report:
    """The report of each policy's trace (one section of metrics per policy), to go into
    SCAN/eval/places/; `gt` is the simulated scan and `config` the simulation's (named in the notes)."""
    return Report(
        task=TASK,
        metrics={name: policy_metrics(tr) for name, tr in traces.items()},
        headline=tuple(f"{p}.{k}" for p in traces for k in HEADLINE),
        out=default_out(Path(gt), TASK),
        matches=dict(traces),
        figures={"timeline": lambda: plot(traces)},
        notes=f"Simulation on `{gt}`, knowledge base `{config['kb']}`, detector seed {config['seed']}.",
        read=(Path(gt),),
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
