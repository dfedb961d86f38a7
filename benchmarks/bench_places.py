"""Place categorization with an active line of sight (issue 9), in one run.

1. Simulation: 3 home presets (home3, home-manhattan, home-free) × layout seeds 0–2 (the method was tuned
   on home3/home-free seeds 100–102 only), each simulated with detector seeds 0–2, for the four pan
   policies and both knowledge bases. Final accuracy is pooled over all place visits, the time to a
   correct categorization is the median over all first visits (eval/places.py). Targets: the MDP beats
   fixed, rotating and explore on final accuracy and on median time to correct (curated table); the
   open-vocabulary knowledge base's MDP final accuracy within 10 points of the curated one's.
2. Planning speed: the MDP (horizon 10, replanned every step) along a 200-step path through a home,
   against the `fixed` policy's run of the same loop (the baseline measured in the same run); < 1 s.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import alternate, median

PRESETS = ("home3", "home-manhattan", "home-free")
LAYOUT_SEEDS = (0, 1, 2)
DETECTOR_SEEDS = (0, 1, 2)
KBS = ("curated", "open-vocabulary")
PLAN_STEPS, PLAN_HORIZON = 200, 10


def _synth(out: Path, preset: str, seed: int) -> Path:
    from pipelines.io.config import resolve_config
    from pipelines.io.tables.gt import LAYOUT_JSON
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS as SYNTH_PRESETS
    from pipelines.synth.synth_config import SPEC

    if not LAYOUT_JSON.path(out).exists():
        sets = [f"seed={seed}", "width=160", "height=120", 'detector="none"', "fps=2", "gt_points_per_m2=5"]
        synth_stage.run(
            synth_stage.Inputs(), out, resolve_config(SPEC, SYNTH_PRESETS, preset, overrides=sets), force=True
        )
    return out


def _pooled(runs: list[dict]) -> dict:
    """Final accuracy over all visits, mean accuracy over all steps, median time and distance over all
    first visits."""
    from eval.places import first_visit_settling, visits

    finals, steps, times, dists = [], [], [], []
    for tr in runs:
        correct = tr["pred"] == tr["true"]
        finals += [bool(correct[b - 1]) for _, b in visits(tr["place"])]
        steps += correct[tr["place"] >= 0].tolist()
        settle = first_visit_settling(tr)
        times += [s[0] for s in settle]
        dists += [s[1] for s in settle]
    t = np.array(times)
    return {
        "final_accuracy": float(np.mean(finals)),
        "mean_accuracy": float(np.mean(steps)),
        "time_to_correct_s": float(np.median(t)),
        "distance_to_correct_m": float(np.median(dists)),
        "time_to_correct_mean_finite_s": float(np.mean(t[np.isfinite(t)])),
        "never_correct": float(np.mean(~np.isfinite(t))),
        "visits": len(finals),
        "first_visits": len(times),
    }


def _simulation(work: Path) -> dict:
    from pipelines.io.config import resolve_config
    from pipelines.places.places_config import SIM_CONFIG
    from pipelines.places.simulate import load_world, simulate

    config = resolve_config(SIM_CONFIG)
    runs: dict[str, dict[str, list[dict]]] = {kb: {p: [] for p in config["policies"]} for kb in KBS}
    t0 = time.perf_counter()
    for preset in PRESETS:
        for seed in LAYOUT_SEEDS:
            world = load_world(_synth(work / f"{preset}-{seed}", preset, seed), config["step_s"])
            for det_seed in DETECTOR_SEEDS:
                for kb in KBS:
                    for policy in config["policies"]:
                        cfg = {**config, "seed": det_seed, "kb": kb}
                        runs[kb][policy].append(simulate(world, cfg, policy))
    result: dict = {"homes": len(PRESETS) * len(LAYOUT_SEEDS), "detector_seeds": len(DETECTOR_SEEDS)}
    for kb in KBS:
        result[kb] = {p: _pooled(r) for p, r in runs[kb].items()}
    cur, ov = result["curated"], result["open-vocabulary"]
    others = [p for p in cur if p != "mdp"]
    result["targets_met"] = {
        "mdp_final_accuracy_best": all(
            cur["mdp"]["final_accuracy"] > cur[p]["final_accuracy"] for p in others
        ),
        "mdp_time_to_correct_best": all(
            cur["mdp"]["time_to_correct_s"] < cur[p]["time_to_correct_s"] for p in others
        ),
        "open_vocabulary_within_10_points": abs(cur["mdp"]["final_accuracy"] - ov["mdp"]["final_accuracy"])
        <= 0.10,
    }
    result["simulation_s"] = round(time.perf_counter() - t0, 1)
    return result


def _planning(work: Path) -> dict:
    from pipelines.io.config import resolve_config
    from pipelines.places.categorize import label_rows
    from pipelines.places.knowledge import knowledge_base
    from pipelines.places.path import resample
    from pipelines.places.places_config import SIM_CONFIG
    from pipelines.places.schedule import run_schedule
    from pipelines.places.simulate import load_world
    from pipelines.places.viewmodel import ViewModel

    config = {**resolve_config(SIM_CONFIG), "horizon": PLAN_HORIZON}
    world = load_world(_synth(work / "home3-0", "home3", 0), config["step_s"])
    path = world.path
    step = (path.t[-1] - path.t[0]) / (PLAN_STEPS - 1)
    path = resample(path.t, path.xy, step)
    assert len(path) == PLAN_STEPS, len(path)
    kb = knowledge_base(config["kb"], tuple(config["categories"]), config["kb_temperature"])
    rows = label_rows(kb, world.labels)[:-1]
    belief = np.full((len(world.places), len(config["categories"])), 1.0 / len(config["categories"]))
    t0 = time.perf_counter()
    model = ViewModel(world.places, world.segments, path.xy, path.yaw, config)
    model_s = time.perf_counter() - t0

    def schedule(policy: str) -> object:
        return lambda: run_schedule(policy, model, config, step, rows, lambda: belief)

    times = alternate({"mdp": schedule("mdp"), "fixed": schedule("fixed")}, rounds=5)
    mdp, fixed = median(times["mdp"].wall_s), median(times["fixed"].wall_s)
    return {
        "steps": PLAN_STEPS,
        "horizon": PLAN_HORIZON,
        "view_model_s": round(model_s, 4),
        "mdp_plan_s": round(mdp, 4),
        "fixed_loop_s": round(fixed, 4),
        "mdp_over_fixed": round(mdp / fixed, 2),
        "mdp_with_view_model_s": round(mdp + model_s, 4),
        "targets_met": {"plan_200_steps_<1s": mdp + model_s < 1.0},
    }


def run() -> dict:
    work = Path(os.environ.get("SEMMAP_BENCH_PLACES_DIR") or tempfile.mkdtemp(prefix="bench_places_"))
    return {"simulation": _simulation(work), "planning": _planning(work)}
