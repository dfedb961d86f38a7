"""Spatio-temporal refinement of detections: refined against unrefined, in one run (issue 5).

1. Synth: home3 at 640×480, the `realistic` and `harsh` simulated detectors, seeds 0–2 (the method was
   tuned on seeds 10 and 11 only), at the generator's default frame rate (5 frames/s). Each scan's own
   detections (unrefined) and `semmap refine-detections` of them in both modes — `causal` (the paper's
   forward filter) and `both` (the default offline forward–backward refinement) — are scored by
   `eval.detections.evaluate`; the targets are ratios of the means over the six scans (recall ×≥1.3,
   F1 ×≥1.2, entropy −≥40 %, precision ≥0.9×) and the refinement's time per frame (≤ 20 ms), checked
   for each mode. Ablations of the default mode on the same scans: without depth (rotation-only
   propagation) and the class filter alone (no re-proposals).
2. Frame-rate sensitivity: seed 0 of each detector at 2.5 and 10 frames/s, both modes.
3. TUM fr3/long_office_household: the 2585-frame YOLO detections (real, poses only) imported with
   `semmap import tum-detections` and refined in both modes: label-flip rate along tracks of the input
   labels (via `source_det`) against the refined labels of the same rows, and the run's wall time (< 60 s).
Refinements run in a fresh `semmap` process each (wall time of the whole command).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, SkipBenchmarkError, data_dir
from pipelines.io.tables.scan import FRAMES

SEEDS = (0, 1, 2)
DETECTORS = ("realistic", "harsh")
FPS = float(os.environ.get("SEMMAP_BENCH_REFINE_FPS", 5.0))
SENSITIVITY_FPS = (2.5, 10.0)
KEYS = ("precision", "recall", "f1", "mean_entropy", "ap_50", "label_flip_rate")
MODES = {"causal": ["--preset", "causal"], "both": []}  # both: the default
ABLATIONS = {"no-depth": ["--preset", "no-depth"], "filter-only": ["--preset", "filter-only"]}
TUM = "tum_fr3_long_office_yolo"


def _synth(out: Path, detector: str, seed: int, fps: float) -> Path:
    from pipelines.io.config import resolve_config
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS, SPEC

    if not FRAMES.path(out).exists():
        sets = [f"seed={seed}", f'detector="{detector}"', f"fps={fps}", "width=640", "height=480"]
        synth_stage.run(
            synth_stage.Inputs(), out, resolve_config(SPEC, PRESETS, "home3", overrides=sets), force=True
        )
    return out


def _semmap(*args: object) -> tuple[dict, float]:
    """Run `semmap ARGS --json` in a fresh process: its JSON summary and its wall time (s)."""
    cmd = [sys.executable, "-c", "from semmap_cli.main import main; main()", *map(str, args), "--json"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"semmap {' '.join(map(str, args))} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout), wall


def _scores(pred: Path, gt: Path) -> dict:
    from eval.detections import evaluate

    rep = evaluate(pred, gt).metrics
    return {k: rep[k] for k in (*KEYS, "time_per_frame_s")}


def _mean(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(vals)) if vals else float("nan")


def _compare(raw: list[dict], refined: list[dict]) -> dict:
    """Means of both and the ratios of the means (entropy and flips as relative change)."""
    out = {}
    for k in KEYS:
        a, b = _mean(raw, k), _mean(refined, k)
        out[f"{k}.unrefined"], out[f"{k}.refined"] = a, b
        out[f"{k}.{'change' if k in ('mean_entropy', 'label_flip_rate') else 'ratio'}"] = (
            b / a - 1 if k in ("mean_entropy", "label_flip_rate") else b / a
        )
    return out


def _refine(scan: Path, out: Path, *extra: str) -> dict:
    summary, wall = _semmap("refine-detections", scan, out, "--force", *extra)
    t, c = summary["timings_s"], summary["counts"]
    return {
        "ms_per_frame": 1000 * t["per_frame"],
        "ms_per_frame_with_masks_io": 1000 * t["per_frame_with_masks_io"],
        "frames": c["frames"],
        "reproposed": c["reproposed"],
        "wall_s": wall,
    }


def _targets(result: dict) -> dict:
    return {
        "recall_x1.3": result["recall.ratio"] >= 1.3,
        "f1_x1.2": result["f1.ratio"] >= 1.2,
        "entropy_-40%": result["mean_entropy.change"] <= -0.4,
        "precision_>=0.9x": result["precision.ratio"] >= 0.9,
        "overhead_<=20ms": result["ms_per_frame_max"] <= 20.0,
    }


def _ratios(c: dict) -> dict:
    return {k: v for k, v in c.items() if k.endswith(("ratio", "change"))}


def _synth_part(work: Path) -> dict:
    raw, per_scan = [], {}
    refined: dict[str, list[dict]] = {mode: [] for mode in MODES}
    runs: dict[str, list[dict]] = {mode: [] for mode in MODES}
    ablations: dict[str, list[dict]] = {name: [] for name in ABLATIONS}
    for detector in DETECTORS:
        for seed in SEEDS:
            name = f"{detector}-{seed}"
            scan = _synth(work / f"home3-{name}", detector, seed, FPS)
            raw.append(_scores(scan, scan))
            per_scan[name] = {"unrefined": {k: raw[-1][k] for k in ("recall", "f1", "precision")}}
            for mode, args in MODES.items():
                out = work / f"out-{name}-{mode}"
                runs[mode].append(_refine(scan, out, *args))
                refined[mode].append(_scores(out, scan))
                per_scan[name][mode] = {k: refined[mode][-1][k] for k in ("recall", "f1", "precision")}
                per_scan[name][mode]["ms_per_frame"] = runs[mode][-1]["ms_per_frame"]
            per_scan[name]["frames"] = runs["both"][-1]["frames"]
            for abl, args in ABLATIONS.items():
                _refine(scan, work / f"out-{name}-{abl}", *args)
                ablations[abl].append(_scores(work / f"out-{name}-{abl}", scan))
    result: dict = {"frames_per_scan": [r["frames"] for r in runs["both"]], "fps": FPS}
    for mode in MODES:
        res = _compare(raw, refined[mode])
        for detector in DETECTORS:
            sel = [i for i, n in enumerate(per_scan) if n.startswith(detector)]
            res[detector] = _ratios(_compare([raw[i] for i in sel], [refined[mode][i] for i in sel]))
        res["ms_per_frame"] = _mean(runs[mode], "ms_per_frame")
        res["ms_per_frame_max"] = float(max(r["ms_per_frame"] for r in runs[mode]))
        res["ms_per_frame_with_masks_io"] = _mean(runs[mode], "ms_per_frame_with_masks_io")
        res["reproposed"] = int(sum(r["reproposed"] for r in runs[mode]))
        res["targets_met"] = _targets(res)
        result[mode] = res
    result["ablations_of_both"] = {abl: _ratios(_compare(raw, rows)) for abl, rows in ablations.items()}
    result["per_scan"] = per_scan
    return result


def _sensitivity(work: Path) -> dict:
    out = {}
    for fps in SENSITIVITY_FPS:
        for detector in DETECTORS:
            scan = _synth(work / f"home3-{detector}-0-fps{fps:g}", detector, 0, fps)
            raw = _scores(scan, scan)
            for mode, args in MODES.items():
                dst = work / f"out-{detector}-0-fps{fps:g}-{mode}"
                _refine(scan, dst, *args)
                out[f"{mode}.{detector}.fps{fps:g}"] = _ratios(_compare([raw], [_scores(dst, scan)]))
    return out


def _tum(work: Path) -> dict:
    src = data_dir() / TUM
    if not src.is_dir():
        raise SkipBenchmarkError(f"{src} not found (set SEMMAP_DATA_DIR)")
    from eval.detections import evaluate

    scan = work / "tum-long-office"
    if not FRAMES.path(scan).exists():
        _semmap("import", "tum-detections", src, scan, "--set", 'rgb_list="rgb_full_demo.txt"', "--force")
    result = {}
    for mode, args in MODES.items():
        run = _refine(scan, work / f"out-tum-{mode}", *args)
        rep = evaluate(work / f"out-tum-{mode}", scan).metrics
        source = rep["flips"]["source"]["rate"]
        same_rows = rep["flips"]["tracks_on_source_rows"]["rate"]
        result[mode] = {
            "frames": run["frames"],
            "reproposed": run["reproposed"],
            "label_flip_rate.source": source,
            "label_flip_rate.refined_same_rows": same_rows,
            "label_flip_rate.refined_all_rows": rep["label_flip_rate"],
            "flip_rate_change": same_rows / source - 1,
            "run_s": run["wall_s"],
            "ms_per_frame": run["ms_per_frame"],
            "targets_met": {"flips_-50%": same_rows <= 0.5 * source, "run_<60s": run["wall_s"] < 60.0},
        }
    return result


def run() -> dict:
    work = Path(os.environ.get("SEMMAP_BENCH_REFINE_DIR") or tempfile.mkdtemp(prefix="bench_refine_"))
    result = {"synth": _synth_part(work), "frame_rate": _sensitivity(work)}
    try:
        result["tum_long_office"] = _tum(work)
    except SkipBenchmarkError as exc:
        result["tum_long_office"] = {"skipped": str(exc)}
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
