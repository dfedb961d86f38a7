"""LTC-Mapping object maps: accuracy, long-term consistency and speed against the naive baseline (issue 6).

1. Synth presets home3, home-manhattan and home-free × seeds 0–2 (the method was tuned on seeds ≥ 10),
   each generated as two sessions (`sessions=2`, `change=0.2`: a fifth of the objects moved, removed
   or added) with the `realistic` detector and `amcl-like` poses. Session 1 of a two-session run is
   exactly the single-session scan of the same seed, so one generation serves both parts. Both presets
   of the stage (`ltc`, the method; `naive`: IoU-only association, no corner flags, no merging, no
   non-detections) map session 1, scored against session 1 (box AP and F1, duplicates, fragments,
   class accuracy, point AP), then session 2 on top of their own session-1 map, scored against session
   2 (long term). Accuracy figures are the means over the 9 scans; long-term rates are pooled over every
   changed (or unchanged) object of the 9 scenes (a scene has only about four changes). "The baseline
   keeps the moved objects": it handles at most half of them, and fewer than LTC.
   Scans are 320×240 at 2 frames/s of the robot's drive (130–340 frames per session, about 210 on
   average; the coverage looks are planned at that rate, so every object is still seen): `semmap synth`
   renders 640×480 at about 20 frames/s on these 2 cores, and 18 sessions of it would take longer than
   the whole benchmark may (about 8 minutes; this one takes 4–5). The detector's error model and the
   stage's pixel thresholds are expressed at 640×480 and scale with the image.
   Both presets also map the same sessions after `semmap refine-poses` (docs/poses.md), scored the same
   way against the same truth: `given` and `refined` in the results, each with its own targets.
   And both map session 1 from the refined detections (`semmap refine-detections`, then `semmap objects
   --detections OUT/detections`; docs/refine-detections.md), scored the same way: `detections` in the results
   holds the session-1 figures from the raw detections (the `given` ones) next to the refined ones.
2. Speed: the `ltc` stage on a 640×480 scan of SPEED_FRAMES frames: frames/s of its frame loop without
   the time it waited for decoded images, the per-step breakdown of its manifest timings, and the
   decode-only rate of the same reader (the floor every stage is measured against).
Eval figures come from `eval.objects.evaluate` (docs/eval-objects.md). Sizes can be changed for a
quick look with SEMMAP_BENCH_OBJ_WIDTH, _HEIGHT, _FPS, _SPEED_FRAMES, the scenes with _PRESETS and
_SEEDS (comma-separated); SEMMAP_BENCH_OBJ_DIR keeps (and reuses) the generated scans.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

PRESETS = tuple(os.environ.get("SEMMAP_BENCH_OBJ_PRESETS", "home3,home-manhattan,home-free").split(","))
SEEDS = tuple(int(s) for s in os.environ.get("SEMMAP_BENCH_OBJ_SEEDS", "0,1,2").split(","))
METHODS = ("ltc", "naive")
WIDTH = int(os.environ.get("SEMMAP_BENCH_OBJ_WIDTH", 320))
HEIGHT = int(os.environ.get("SEMMAP_BENCH_OBJ_HEIGHT", 240))
FPS = float(os.environ.get("SEMMAP_BENCH_OBJ_FPS", 2.0))
SPEED_FRAMES = int(os.environ.get("SEMMAP_BENCH_OBJ_SPEED_FRAMES", 120))
CHANGE = 0.2
ACCURACY_KEYS = (
    "box.ap_50",
    "box.ap_25",
    "box.f1_50",
    "box.f1_25",
    "box.precision_50",
    "box.recall_50",
    "duplicate_rate",
    "fragment_rate",
    "class_accuracy",
    "point.ap_50",
    "point.ap_25",
    "point.ap",
)
LONGTERM_COUNTS = (
    "changed",
    "handled",
    "moved",
    "handled_moved",
    "removed",
    "handled_removed",
    "unchanged",
    "falsely_removed",
    "stale",
)
TARGETS = {"box.ap_50": 0.70, "duplicate_rate": 0.05, "changed_handled": 0.90, "false_removals": 0.05}
TARGET_FPS = 50.0


def _synth(out: Path, preset: str, seed: int, overrides: list[str]) -> Path:
    from pipelines.io.config import resolve_config
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS as SYNTH_PRESETS
    from pipelines.synth.synth_config import SPEC

    if not out.exists():
        sets = [f"seed={seed}", 'detector="realistic"', 'poses="amcl-like"', *overrides]
        synth_stage.run(
            synth_stage.Inputs(), out, resolve_config(SPEC, SYNTH_PRESETS, preset, overrides=sets)
        )
    return out


def _map(
    scan: Path, out: Path, preset: str, map_dir: Path | None = None, detections: Path | None = None
) -> dict:
    """`semmap objects SCAN OUT --preset PRESET [--map MAP] [--detections DETS]` through the Python
    API: its manifest."""
    from pipelines.io.artifacts import read_manifest
    from pipelines.io.config import resolve_config
    from pipelines.io.inputs import DetectionsSource
    from pipelines.io.scan_reader import Scan
    from pipelines.io.stage import SilentProgress
    from pipelines.objects.boxes.boxes_config import CONFIG
    from pipelines.objects.boxes.boxes_config import PRESETS as OBJECT_PRESETS
    from pipelines.objects.objects_stage import Inputs, floorplan_in, run

    config = resolve_config(CONFIG, OBJECT_PRESETS, preset)
    opened = Scan.open(scan)
    source = DetectionsSource.resolve(detections, opened.root)
    inputs = Inputs(opened, source, floorplan_in(out), map_dir)
    result = run(inputs, out, config, SilentProgress(), force=True)
    return read_manifest(result.out_dir) or {}


def _scores(pred: Path, gt: Path) -> dict:
    from eval.objects import evaluate
    from eval.report import flatten

    return dict(flatten(evaluate(pred, gt).metrics))


def _mean(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(vals)) if vals else None


def _pooled(rows: list[dict]) -> dict:
    """Long-term counts summed over the scenes and the rates of the sums."""
    total = {k: int(sum(r[f"longterm.{k}"] for r in rows)) for k in LONGTERM_COUNTS}

    def rate(a: float, b: int) -> float | None:
        return a / b if b else None

    return {
        "changed_handled": rate(total["handled"], total["changed"]),
        "false_removals": rate(total["falsely_removed"], total["unchanged"]),
        "moved_handled": rate(total["handled_moved"], total["moved"]),
        "removed_handled": rate(total["handled_removed"], total["removed"]),
        **total,
    }


def _at_least(value: float | None, target: float) -> bool:
    return value is not None and value >= target


def _at_most(value: float | None, target: float) -> bool:
    return value is not None and value <= target


def _refined(scan: Path) -> tuple[Path, dict]:
    """`semmap refine-poses SCAN SCAN-refined` (kept when it exists): the refined scan and its pose errors."""
    from pipelines.io.config import resolve_config
    from pipelines.io.scan_reader import Scan
    from pipelines.io.tables.gt import TRAJECTORY
    from pipelines.io.tables.scan import FRAMES
    from pipelines.poses.refine_poses_config import CONFIG, PRESETS
    from pipelines.poses.refine_poses_stage import Inputs, run

    dst = scan.parent / f"{scan.name}-refined"
    t0 = time.perf_counter()
    if not dst.exists():
        run(Inputs(Scan.open(scan)), dst, resolve_config(CONFIG, PRESETS, "default"))
    truth = _poses(TRAJECTORY.path(scan))
    errors = {
        f"{which}_{k}": v
        for which, path in (("given", scan), ("refined", dst))
        for k, v in _pose_errors(_poses(FRAMES.path(path)), truth).items()
    }
    return dst, {**errors, "seconds": time.perf_counter() - t0}


def _refined_detections(scan: Path) -> Path:
    """`semmap refine-detections SCAN SCAN-refdet` (kept when it exists, default preset): its OUT."""
    from pipelines.detections import refine_detections_stage
    from pipelines.detections.refine_detections_config import CONFIG
    from pipelines.io.config import resolve_config
    from pipelines.io.inputs import DetectionsSource
    from pipelines.io.scan_reader import Scan

    out = scan.parent / f"{scan.name}-refdet"
    inputs = refine_detections_stage.Inputs(Scan.open(scan), DetectionsSource.of_scan(scan))
    refine_detections_stage.run(inputs, out, resolve_config(CONFIG))
    return out


def _poses(path: Path) -> np.ndarray:
    import pyarrow.parquet as pq

    return np.array(pq.read_table(path).column("T_world_cam").to_pylist()).reshape(-1, 4, 4)


def _pose_errors(poses: np.ndarray, truth: np.ndarray) -> dict:
    t = np.linalg.norm(poses[:, :3, 3] - truth[:, :3, 3], axis=1)
    cos = (np.einsum("nij,nij->n", poses[:, :3, :3], truth[:, :3, :3]) - 1.0) / 2.0
    r = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return {"t_median_m": float(np.median(t)), "r_median_deg": float(np.median(r))}


def _scene(work: Path, name: str, preset: str, seed: int, seconds: dict) -> dict:
    """Both sessions of one scene mapped by both presets, on the given and on the refined poses: per
    poses and preset the session-1 and session-2 scores."""
    t0 = time.perf_counter()
    sets = [f"width={WIDTH}", f"height={HEIGHT}", f"fps={FPS}", "sessions=2", f"change={CHANGE}"]
    root = _synth(work / name, preset, seed, sets)
    seconds["synth"] += time.perf_counter() - t0
    sessions = {"given": (root / "session1", root / "session2")}
    (r1, e1), (r2, _) = _refined(root / "session1"), _refined(root / "session2")
    sessions["refined"] = (r1, r2)
    seconds["refine_poses"] += e1.pop("seconds")
    out: dict = {"pose_errors": e1}
    for poses, (s1, s2) in sessions.items():
        out[poses] = {}
        for method in METHODS:
            o1, o2 = work / f"out-{name}-{poses}-{method}-s1", work / f"out-{name}-{poses}-{method}-s2"
            t0 = time.perf_counter()
            frames = _map(s1, o1, method)["counts"]["frames"]
            _map(s2, o2, method, map_dir=o1)
            t1 = time.perf_counter()
            out[poses][method] = {
                "s1": _scores(o1, root / "session1"),
                "s2": _scores(o2, root / "session2"),
                "frames": frames,
            }
            seconds[f"map_{method}"] += t1 - t0
            seconds["eval"] += time.perf_counter() - t1
    t0 = time.perf_counter()
    dets = _refined_detections(root / "session1")
    seconds["refine_detections"] += time.perf_counter() - t0
    out["refined_detections"] = {}
    for method in METHODS:
        o1 = work / f"out-{name}-refdet-{method}-s1"
        _map(root / "session1", o1, method, detections=dets)
        out["refined_detections"][method] = {"s1": _scores(o1, root / "session1")}
    return out


def _detections_summary(scenes: dict) -> dict:
    """Session-1 means over the scenes per preset from the raw detections (the given poses' maps) and
    from the refined ones, and refined − raw."""
    result: dict = {}
    for method in METHODS:
        raw = [sc["given"][method]["s1"] for sc in scenes.values()]
        ref = [sc["refined_detections"][method]["s1"] for sc in scenes.values()]
        raw_mean, ref_mean = (
            {k: _mean(raw, k) for k in ACCURACY_KEYS},
            {k: _mean(ref, k) for k in ACCURACY_KEYS},
        )
        delta = {k: None if raw_mean[k] is None or ref_mean[k] is None else ref_mean[k] - raw_mean[k]
                 for k in ACCURACY_KEYS}  # fmt: skip
        result[method] = {"raw": raw_mean, "refined": ref_mean, "refined_minus_raw": delta}
    return result


def _summary(scenes: dict, poses: str) -> dict:
    """Means over the scenes of one pose variant, per preset, and the issue's targets."""
    result: dict = {}
    for method in METHODS:
        s1 = [sc[poses][method]["s1"] for sc in scenes.values()]
        result[method] = {k: _mean(s1, k) for k in ACCURACY_KEYS}
        result[method]["gt_objects_mean"] = _mean(s1, "counts.gt")
        result[method]["map_objects_mean"] = _mean(s1, "counts.map")
        result[method]["longterm"] = _pooled([sc[poses][method]["s2"] for sc in scenes.values()])
    ltc, naive = result["ltc"], result["naive"]
    result["targets_met"] = {
        "box.ap_50>=0.70": _at_least(ltc["box.ap_50"], TARGETS["box.ap_50"]),
        "duplicate_rate<=0.05": _at_most(ltc["duplicate_rate"], TARGETS["duplicate_rate"]),
        "changed_handled>=0.90": _at_least(ltc["longterm"]["changed_handled"], TARGETS["changed_handled"]),
        "false_removals<=0.05": _at_most(ltc["longterm"]["false_removals"], TARGETS["false_removals"]),
        "fewer_duplicates_than_naive": ltc["duplicate_rate"] < naive["duplicate_rate"],
        "higher_f1_50_than_naive": ltc["box.f1_50"] > naive["box.f1_50"],
        "naive_keeps_moved_objects": _at_most(naive["longterm"]["moved_handled"], 0.5)
        and naive["longterm"]["moved_handled"] < (ltc["longterm"]["moved_handled"] or 0.0),
    }
    result["per_scan"] = {
        name: {
            method: {
                "box.ap_50": sc[poses][method]["s1"]["box.ap_50"],
                "box.f1_50": sc[poses][method]["s1"]["box.f1_50"],
                "duplicate_rate": sc[poses][method]["s1"]["duplicate_rate"],
                "changed_handled": sc[poses][method]["s2"]["longterm.changed_handled"],
                "false_removals": sc[poses][method]["s2"]["longterm.false_removals"],
            }
            for method in METHODS
        }
        for name, sc in scenes.items()
    }
    return result


def _accuracy(work: Path) -> dict:
    steps = ("synth", "refine_poses", "refine_detections", *(f"map_{m}" for m in METHODS), "eval")
    seconds = dict.fromkeys(steps, 0.0)
    scenes = {f"{p}-{s}": _scene(work, f"{p}-{s}", p, s, seconds) for p in PRESETS for s in SEEDS}
    errors = [sc["pose_errors"] for sc in scenes.values()]
    return {
        "resolution": f"{WIDTH}x{HEIGHT}",
        "fps_of_drive": FPS,
        "change": CHANGE,
        "frames_session1": [sc["given"]["ltc"]["frames"] for sc in scenes.values()],
        "scenes": len(scenes),
        "pose_errors_session1": {k: _mean(errors, k) for k in errors[0]},
        "given": _summary(scenes, "given"),
        "refined": _summary(scenes, "refined"),
        "detections": _detections_summary(scenes),
        "seconds": seconds,
    }


def _decode_fps(scan: Path) -> float:
    """Depth decoded by the scan reader alone, frames/s (the stage decodes masks on its own threads)."""
    from pipelines.io.scan_reader import Scan

    s = Scan.open(scan)
    t0 = time.perf_counter()
    n = sum(1 for _ in s.iter_frames(rgb=False))
    return n / (time.perf_counter() - t0)


def _speed(work: Path) -> dict:
    """frames / (frame loop − waiting for decoded images), from the stage's manifest timings."""
    sets = ["width=640", "height=480", f"frames={SPEED_FRAMES}"]
    scan = _synth(work / "speed-640", "home3", 0, sets)
    manifest = _map(scan, work / "out-speed", "ltc")
    c, t = manifest["counts"], manifest["timings_s"]
    frames = c["frames"]
    busy = t["frame_loop"] - t["decode_wait"]
    fps = frames / busy
    steps = {k: v for k, v in t.items() if k not in ("frame_loop", "compute", "per_frame", "write", "total")}
    return {
        "frames": frames,
        "fps_excluding_decode": fps,
        "fps_compute": c.get("fps_compute"),
        "fps_with_decode": c.get("fps"),
        "decode_only_fps": _decode_fps(scan),
        "target_fps": TARGET_FPS,
        "target_met": fps >= TARGET_FPS,
        "ms_per_frame": {k: 1000.0 * v / frames for k, v in steps.items()},
        "write_s": t["write"],
        "total_s": t["total"],
    }


def run() -> dict:
    work = Path(os.environ.get("SEMMAP_BENCH_OBJ_DIR") or tempfile.mkdtemp(prefix="bench_objects_"))
    t0 = time.perf_counter()
    result = {"accuracy": _accuracy(work)}
    result["speed_640x480"] = _speed(work)
    result["bench_seconds"] = time.perf_counter() - t0
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
