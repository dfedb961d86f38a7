"""Sigma-FP floor plans: accuracy on synth presets × seeds, ablations, a dense baseline, speed, memory.

Must-show table of issue 4. Scans come from `semmap synth` (pipelines.synth.synth_stage); contenders that
are timed or whose peak memory is reported run in a fresh subprocess each (peak RSS is per process).
Accuracy scans are 160×120, where the stage's default sample grid (160 wide) is the full image, the same
angular sampling as 640×480 at stride 4; speed is measured on a 640×480 scan.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, SkipBenchmarkError, require_data
from eval.floorplan import HEADLINE_KEYS
from pipelines.io.tables import scan as scan_files

PRESETS = ("home3", "home-manhattan", "home-free")
LARGE_PRESETS = ("home-large", "home-large-free", "home-large-corridor")  # the realistic suite (issue 18)
SEEDS = (0, 1, 2)
# The realistic suite also holds seeds 3-4, never looked at while its method was developed (issue 18's
# must-show names >= 3 layouts x 3 seeds): its defaults were chosen on seeds 0-2.
LARGE_SEEDS = (0, 1, 2, 3, 4)
# Seeds 5-6 were generated after d0deca8's choices and are reported apart, outside the targets: the
# method's level on layouts no default was chosen on (seeds 3-4 have been studied since).
FRESH_SEEDS = (5, 6)
# the realistic suite's world frames: the layout's own (origin at a footprint corner), and the same scans
# moved by (25, −18) m and turned 37° (the invariance check: every metric within INVARIANCE_TOL)
MOVED = ("world_offset_m=[25.0, -18.0]", "world_yaw_deg=37.0")
INVARIANCE_TOL = 0.02
FRAMES = int(os.environ.get("SEMMAP_BENCH_FP_FRAMES", 300))
SPEED_FRAMES = int(os.environ.get("SEMMAP_BENCH_FP_SPEED_FRAMES", 100))
ABLATION_SEEDS = SEEDS  # the drifting-pose ablations run on as many seeds as the accuracy suites
ABLATIONS = {
    "sigma-fp": [],
    "exact-poses": ["pose_uncertainty=false"],
    "equal-weights": ['weighting="equal"'],
}
TARGETS = {"walls.f1_50": 0.90, "doors.f1_50": 0.80, "windows.f1_50": 0.70, "rooms.f1": 0.90}
LARGE_TARGETS = {"walls.f1_50": 0.90, "doors.f1_50": 0.80, "windows.f1_50": 0.70, "rooms.f1": 0.85}


def _synth(
    out: Path,
    preset: str,
    seed: int,
    poses: str,
    frames: int,
    width: int = 160,
    height: int = 120,
    world: tuple[str, ...] = (),
) -> Path:
    from pipelines.io.config import resolve_config
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS as SYNTH_PRESETS
    from pipelines.synth.synth_config import SPEC

    if not scan_files.FRAMES.path(out).exists():
        cfg = resolve_config(
            SPEC,
            SYNTH_PRESETS,
            preset,
            overrides=[
                f"seed={seed}",
                f'poses="{poses}"',
                f"frames={frames}",
                f"width={width}",
                f"height={height}",
                *world,
            ],
        )
        synth_stage.run(synth_stage.Inputs(), out, cfg, force=True)
    return out


def _child(*args: str) -> dict:
    """Run `python -m benchmarks.bench_floorplan ARGS` and return its JSON line (with its peak RSS)."""
    r = subprocess.run(
        [sys.executable, "-m", "benchmarks.bench_floorplan", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    if r.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# --- child commands -------------------------------------------------------------------------------------


def child_floorplan(scan: str, out: str, *sets: str) -> dict:
    """The stage on one scan: its counts, timings and this process's peak RSS."""
    from pipelines.floorplan import CONFIG, Inputs, run
    from pipelines.floorplan import PRESETS as FP_PRESETS
    from pipelines.io.config import resolve_config
    from pipelines.io.scan_reader import Scan

    config = resolve_config(CONFIG, FP_PRESETS, overrides=list(sets))
    base = _peak_rss_mb()
    res = run(Inputs(Scan.open(scan)), Path(out), config, force=True)
    return {
        "counts": res.counts,
        "timings_s": res.timings_s,
        "peak_rss_mb": _peak_rss_mb(),
        "rss_before_mb": base,
    }


def child_decode(scan: str) -> dict:
    """The floor of every stage: decoding the depth of every frame with the same reader."""
    from pipelines.io.scan_reader import Scan

    s = Scan.open(scan)
    t0 = time.perf_counter()
    n = sum(1 for _ in s.iter_frames(rgb=False))
    return {"frames": n, "time_s": time.perf_counter() - t0}


def child_dense(scan: str, out: str) -> dict:
    """Open3D detect_planar_patches on the fused 2 cm voxel cloud of all frames; vertical patches: walls."""
    import open3d as o3d

    from pipelines.io.scan_reader import Scan

    base = _peak_rss_mb()
    t0 = time.perf_counter()
    s = Scan.open(scan)
    cloud = o3d.geometry.PointCloud()
    for f in s.iter_frames(rgb=False):
        pts, _ = s.camera.depth_to_points(f.depth)
        pts = pts[(pts[:, 2] > 0.3) & (pts[:, 2] < 4.5)]
        cloud.points.extend(o3d.utility.Vector3dVector(pts @ f.T_world_cam[:3, :3].T + f.T_world_cam[:3, 3]))
    cloud = cloud.voxel_down_sample(0.02)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
    boxes = cloud.detect_planar_patches()
    walls = []
    for b in boxes:
        R, ext, c = np.asarray(b.R), np.asarray(b.extent), np.asarray(b.center)
        k = int(np.argmin(ext))
        n = R[:, k]
        if abs(n[2]) > np.sin(np.radians(10)):
            continue
        u = np.array([-n[1], n[0]]) / np.hypot(n[0], n[1])
        corners = np.asarray(b.get_box_points())
        along = (corners[:, :2] - c[:2]) @ u
        walls.append(
            {
                "start": (c[:2] + u * along.min()).tolist(),
                "end": (c[:2] + u * along.max()).tolist(),
                "z0": float(corners[:, 2].min()),
                "z1": float(corners[:, 2].max()),
            }
        )
    elapsed = time.perf_counter() - t0
    Path(out).write_text(json.dumps(walls))
    return {
        "time_s": elapsed,
        "points": len(cloud.points),
        "patches": len(boxes),
        "walls": len(walls),
        "peak_rss_mb": _peak_rss_mb(),
        "rss_before_mb": base,
    }


# --- parent ------------------------------------------------------------------------------------------


def _evaluate(pred: Path, gt: Path) -> dict:
    from eval.floorplan import evaluate

    return evaluate(pred, gt).metrics


def _dense_f1(walls_json: Path, gt: Path) -> float:
    from eval.floorplan import Quad, load_ground_truth, quad_metrics

    pred = [
        Quad(np.asarray(w["start"]), np.asarray(w["end"]), w["z0"], w["z1"])
        for w in json.loads(walls_json.read_text())
    ]
    return quad_metrics(pred, load_ground_truth(gt).walls)[0]["f1_50"]


def _subset_scan(src: Path, dst: Path, n: int) -> Path:
    """A scan folder of the first n frames of src, sharing its images through symlinks."""
    dst.mkdir(parents=True, exist_ok=True)
    scan_files.SCAN_JSON.path(dst).write_text(scan_files.SCAN_JSON.path(src).read_text())
    for d in ("rgb", "depth"):
        if not (dst / d).exists():
            (dst / d).symlink_to(src / d)
    scan_files.FRAMES.write(scan_files.FRAMES.read(src, columns=()).slice(0, n), dst)
    return dst


def _kitchen(work: Path) -> Path:
    """The 7-Scenes red kitchen (1000 frames) imported once as a scan folder (images linked)."""
    from click.testing import CliRunner

    from semmap_cli.main import cli

    dst = work / "kitchen"
    if not scan_files.FRAMES.path(dst).exists():
        src = require_data("7scenes_redkitchen_1000")
        r = CliRunner().invoke(cli, ["import", "7scenes", str(src), str(dst), "--link", "-q"])
        if r.exit_code != 0:
            raise RuntimeError(f"importing the kitchen failed: {r.output}")
    return dst


def _mean(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
    return float(np.mean(vals)) if vals else float("nan")


def _flat(report: dict) -> dict:
    from eval.report import flatten

    return dict(flatten(report))


def _accuracy(rows: list[dict], targets: dict) -> tuple[dict, dict]:
    """Mean headline metrics (and the worst walls F1) of per-scan rows, and which targets they meet."""
    acc = {k: _mean(rows, k) for k in (*HEADLINE_KEYS, "nees_ratio")}
    acc["min_walls_f1_50"] = float(min(r["walls.f1_50"] for r in rows))
    met = {
        **{k: acc[k] >= v for k, v in targets.items()},
        "thickness_mae_m": acc["thickness_mae_m"] <= 0.03,
        "nees_within_0.5_2x": 0.5 <= acc["nees_ratio"] <= 2.0,
    }
    return acc, met


def _suite(
    work: Path, presets: tuple[str, ...], seeds: tuple[int, ...], world: tuple[str, ...] = (), tag: str = ""
) -> list[dict]:
    """Per-scan flat reports (with time and peak RSS) of the stage on presets × seeds, amcl-like poses."""
    rows = []
    for preset in presets:
        for seed in seeds:
            scan = _synth(work / f"{preset}-{seed}-amcl{tag}", preset, seed, "amcl-like", FRAMES, world=world)
            out = work / f"out-{preset}-{seed}-amcl{tag}"
            ours = _child("floorplan", str(scan), str(out))
            rep = _flat(_evaluate(out, scan))
            rows.append({**rep, "scan": f"{preset}-{seed}", "seed": seed,
                         "time_s": ours["timings_s"]["total"], "peak_rss_mb": ours["peak_rss_mb"],
                         "counts": ours["counts"]})  # fmt: skip
    return rows


def _ablations(work: Path, presets: tuple[str, ...]) -> dict:
    """Walls F1@0.5 of the stage and its ablations: drifting poses on seeds `ABLATION_SEEDS` of presets (one
    seed alone decides by a wall or two: on seed 0 of the realistic suite equal weights led, on seeds 1-2
    Sigma-FP did), amcl-like poses on seed 0 for reference. Per-scan figures are kept next to the means."""
    abl: dict = {}
    for poses, seeds in (("drifting", ABLATION_SEEDS), ("amcl-like", (0,))):
        for name, sets in ABLATIONS.items():
            f1 = {}
            for preset in presets:
                for seed in seeds:
                    tag = "amcl" if poses == "amcl-like" else poses  # amcl-like: the accuracy suite's scan
                    scan = _synth(work / f"{preset}-{seed}-{tag}", preset, seed, poses, FRAMES)
                    out = work / f"out-{preset}-{seed}-{poses}-{name}"
                    _child("floorplan", str(scan), str(out), *sets)
                    f1[f"{preset}-{seed}"] = _evaluate(out, scan)["walls"]["f1_50"] or 0.0  # None: no wall
            abl[f"{poses}.{name}.walls_f1_50"] = float(np.mean(list(f1.values())))
            abl[f"{poses}.{name}.walls_f1_50_by_scan"] = f1
    abl["drifting.sigma_fp_beats_both"] = bool(
        abl["drifting.sigma-fp.walls_f1_50"]
        > max(abl["drifting.exact-poses.walls_f1_50"], abl["drifting.equal-weights.walls_f1_50"])
    )
    return abl


def _difference(a: float | None, b: float | None) -> float:
    """|a − b|; 0 when both are None (nothing to measure in either), inf when only one is."""
    if a is None or b is None:
        return 0.0 if a is b else float("inf")
    return abs(a - b)


def _invariance(plain: list[dict], moved: list[dict]) -> dict:
    """Per headline metric, the largest difference between a scan and the same scan in the moved world;
    the target: every one within INVARIANCE_TOL (the issue's 0.02, in each metric's own unit)."""
    keys = (*HEADLINE_KEYS, "nees_ratio")
    worst = {k: max(_difference(a.get(k), b.get(k)) for a, b in zip(plain, moved, strict=True)) for k in keys}
    return {
        "max_abs_difference": worst,
        "tolerance": INVARIANCE_TOL,
        "target_met": all(v <= INVARIANCE_TOL for v in worst.values()),
    }


def run() -> dict:
    work = Path(os.environ.get("SEMMAP_BENCH_FP_DIR") or tempfile.mkdtemp(prefix="bench_floorplan_"))
    result: dict = {"frames_per_scan": FRAMES, "resolution": "160x120"}
    # 1. accuracy: 3 presets × 3 seeds, amcl-like, and the dense baseline on the same scans
    rows = _suite(work, PRESETS, SEEDS)
    dense = []
    for preset in PRESETS:
        for seed in SEEDS:
            scan = work / f"{preset}-{seed}-amcl"
            d = _child("dense", str(scan), str(work / f"dense-{preset}-{seed}.json"))
            dense.append({"f1_50": _dense_f1(work / f"dense-{preset}-{seed}.json", scan), **d})
    result["accuracy"], result["accuracy_targets_met"] = _accuracy(rows, TARGETS)
    result["per_scan_walls_f1_50"] = {r["scan"]: r["walls.f1_50"] for r in rows}
    result["dense_baseline"] = {
        "walls.f1_50": _mean(dense, "f1_50"),
        "time_s": _mean(dense, "time_s"),
        "peak_rss_mb": _mean(dense, "peak_rss_mb"),
        "fused_points": _mean(dense, "points"),
        "sigma_fp_walls.f1_50": result["accuracy"]["walls.f1_50"],
        "sigma_fp_time_s": _mean(rows, "time_s"),
        "sigma_fp_peak_rss_mb": _mean(rows, "peak_rss_mb"),
    }
    # 1b. the realistic suite (issue 18): large homes, origin at a corner and in a moved world
    large = _suite(work, LARGE_PRESETS, LARGE_SEEDS)
    moved = _suite(work, LARGE_PRESETS, LARGE_SEEDS, MOVED, "-moved")
    result["realistic"], result["realistic_targets_met"] = _accuracy(large, LARGE_TARGETS)
    result["realistic_moved"] = _accuracy(moved, LARGE_TARGETS)[0]
    result["realistic_seeds_0_2"] = _accuracy([r for r in large if r["seed"] in SEEDS], LARGE_TARGETS)[0]
    result["realistic_seeds_3_4"] = _accuracy([r for r in large if r["seed"] not in SEEDS], LARGE_TARGETS)[0]
    fresh = _suite(work, LARGE_PRESETS, FRESH_SEEDS)
    result["realistic_fresh_seeds_5_6"] = _accuracy(fresh, LARGE_TARGETS)[0]
    result["realistic_per_scan"] = {
        r["scan"]: {
            k: r[k] for k in ("walls.f1_50", "doors.f1_50", "windows.f1_50", "rooms.f1", "nees_ratio")
        }
        for r in large
    }
    result["invariance"] = _invariance(large, moved)
    # 2. ablations on drifting poses (and amcl-like for reference), on both suites
    result["ablations"] = _ablations(work, PRESETS)
    result["realistic_ablations"] = _ablations(work, LARGE_PRESETS)
    # 3. speed at 640×480: the frame loop against the decode floor, with the per-step breakdown
    scan = _synth(work / "speed-640", "home3", 0, "amcl-like", SPEED_FRAMES, 640, 480)
    decode = _child("decode", str(scan))
    ours = _child("floorplan", str(scan), str(work / "out-speed"))
    c, t = ours["counts"], ours["timings_s"]
    result["speed_640x480"] = {
        "frames": c["frames"],
        "fps": c["fps"],
        "decode_only_fps": decode["frames"] / decode["time_s"],
        "target_fps": 30.0,
        "target_met": c["fps"] >= 30.0,
        "ms_per_frame": {
            k: 1000.0 * t[k] / c["frames"]
            for k in ("decode_wait", "wall_points", "patches", "fusion", "openings")
        },
        "refine_s": t["refine"],
        "write_s": t["write"],
    }
    # 3b. speed on real data: the 7-Scenes kitchen's 1000 frames (640×480) against decoding them alone
    try:
        kitchen = _kitchen(work)
    except SkipBenchmarkError as exc:
        result["speed_kitchen"] = f"skipped: {exc}"
    else:
        decode = _child("decode", str(kitchen))
        ours = _child("floorplan", str(kitchen), str(work / "out-kitchen"))
        result["speed_kitchen"] = {
            "frames": ours["counts"]["frames"],
            "fps": ours["counts"]["fps"],
            "decode_only_fps": decode["frames"] / decode["time_s"],
            "time_over_decode": ours["timings_s"]["frame_loop"] / decode["time_s"],
            "target_met": ours["counts"]["fps"] >= 30.0,
        }
    # 4. memory flat in sequence length: first N/10 frames vs all N of the same scan
    long = work / "home3-0-amcl"
    short = _subset_scan(long, work / "home3-0-short", FRAMES // 10)
    m_short = _child("floorplan", str(short), str(work / "out-mem-short"))
    m_long = _child("floorplan", str(long), str(work / "out-mem-long"))
    result["memory"] = {
        "frames_short": FRAMES // 10,
        "frames_long": FRAMES,
        "peak_rss_short_mb": m_short["peak_rss_mb"],
        "peak_rss_long_mb": m_long["peak_rss_mb"],
        "ratio": m_long["peak_rss_mb"] / m_short["peak_rss_mb"],
        "target_met": m_long["peak_rss_mb"] <= 1.2 * m_short["peak_rss_mb"],
    }
    return result


if __name__ == "__main__":
    cmd, *args = sys.argv[1:]
    print(
        json.dumps({"floorplan": child_floorplan, "decode": child_decode, "dense": child_dense}[cmd](*args))
    )
