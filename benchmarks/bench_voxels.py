"""Voxeland object maps (issue 7): accuracy against its baselines and the boxes backend, uncertainty
that flags wrong classes, and integration speed and memory against Open3D's VoxelBlockGrid TSDF.

1. Synth presets home3, home-manhattan and home-free × seeds 0–2 (the method was tuned on seeds ≥ 10)
   with the `harsh` detector (overconfident labels for objects outside the label set, noisy masks)
   and `amcl-like` poses, 320×240 at 2 frames/s of the drive (as bench_objects). Each scan is mapped by
   the voxels presets `voxeland` (the method), `majority` (majority-vote semantic fusion) and `hard`
   (hard instance assignment per voxel), and by the boxes backend (`ltc`), all scored by
   `eval.objects.evaluate` (point level: a sample takes its voxel's instance for the voxel maps, the box
   it falls in for boxes). Means over the 9 scans.
2. Semantic uncertainty: every `voxeland` instance is matched to the ground-truth object most of its
   voxels lie on (nearest gt/instances.ply sample within two voxels: the poses are noisy); it is
   wrongly classified when its label is not that object's (objects outside the label set are always
   wrong). AUROC of `semantic_uncertainty` separating wrong from right, pooled over the 9 scans.
3. Speed and memory: the frames of one scan integrated into the voxel map (the mapper's own
   `integrate`: hits and free space) and into Open3D's VoxelBlockGrid TSDF (tsdf + weight, float32,
   16³ blocks) at the same voxel size, alternating rounds (benchmarks.common.alternate); ms per frame
   and their ratio (target ≤ 2, goal 1.5); bytes per occupied voxel of both (Open3D: its allocated
   blocks over the voxels with weight > 0).
SEMMAP_BENCH_VOX_DIR keeps (and reuses) the generated scans; SEMMAP_BENCH_VOX_SEEDS (e.g. "0") and
SEMMAP_BENCH_VOX_PRESETS shrink it for a quick look.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import alternate, median

PRESETS = tuple(os.environ.get("SEMMAP_BENCH_VOX_PRESETS", "home3,home-manhattan,home-free").split(","))
SEEDS = tuple(int(s) for s in os.environ.get("SEMMAP_BENCH_VOX_SEEDS", "0,1,2").split(","))
METHODS = ("voxeland", "majority", "hard", "boxes")
KEYS = (
    "box.ap_50",
    "box.ap_25",
    "point.ap_50",
    "point.ap_25",
    "point.ap",
    "class_accuracy",
    "duplicate_rate",
)
TARGET_AUROC = 0.80
TARGET_RATIO, GOAL_RATIO = 2.0, 1.5
ROUNDS = 3


def _synth(out: Path, preset: str, seed: int) -> Path:
    from pipelines.io.config import resolve_config
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS as SYNTH_PRESETS
    from pipelines.synth.synth_config import SPEC

    if not out.exists():
        sets = [f"seed={seed}", 'detector="harsh"', 'poses="amcl-like"', "width=320", "height=240", "fps=2.0"]
        synth_stage.run(
            synth_stage.Inputs(), out, resolve_config(SPEC, SYNTH_PRESETS, preset, overrides=sets)
        )
    return out


def _map(scan: Path, out: Path, method: str) -> dict:
    from pipelines.io.artifacts import read_manifest
    from pipelines.io.config import resolve_config
    from pipelines.io.scan_reader import Scan
    from pipelines.objects.backends import get_backend
    from pipelines.objects.objects_stage import Inputs, floorplan_in, run

    backend = get_backend("boxes" if method == "boxes" else "voxels")
    preset = backend.default_preset if method == "boxes" else method
    config = resolve_config(backend.config, backend.presets, preset)
    result = run(Inputs(Scan.open(scan), floorplan=floorplan_in(out)), out, config, force=True)
    return read_manifest(result.out_dir) or {}


def _scores(pred: Path, gt: Path) -> dict:
    from eval.objects import evaluate
    from eval.report import flatten

    return dict(flatten(evaluate(pred, gt).metrics))


def _wrong_and_uncertainty(out: Path, scan: Path) -> tuple[list[bool], list[float]]:
    """Per matched instance of a voxel map: wrongly classified?, its semantic uncertainty (point 2)."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    from pipelines.io.tables import gt as gt_files
    from pipelines.io.tables import objects as map_files

    folder = out / map_files.STAGE_DIR
    objects = map_files.OBJECTS.read(folder).to_pylist()
    voxels = map_files.VOXELS.read(folder)
    size = float(voxels.schema.metadata[map_files.VOXEL_SIZE_KEY])
    v = voxels.to_pandas()
    gt = {r["instance"]: r for r in gt_files.OBJECTS.read(scan).to_pylist()}
    cloud = o3d.t.io.read_point_cloud(str(gt_files.INSTANCES_PLY.path(scan)))
    points, sample_inst = cloud.point["positions"].numpy(), cloud.point["instance"].numpy().ravel()
    tree = cKDTree(points)
    wrong, unc = [], []
    for o in objects:
        keys = np.array(v["key"][v["instance"] == o["instance"]].tolist()).reshape(-1, 3)
        if not len(keys):
            continue
        dist, near = tree.query((keys + 0.5) * size, distance_upper_bound=2 * size)
        hit = sample_inst[near[np.isfinite(dist)]]
        hit = hit[hit > 0]
        if not len(hit):
            continue
        ids, n = np.unique(hit, return_counts=True)
        if n.max() < 0.5 * len(keys):
            continue  # no object holds most of it
        truth = gt[int(ids[n.argmax()])]
        wrong.append(not truth["in_label_set"] or truth["label"] != o["label"])
        unc.append(o["semantic_uncertainty"])
    return wrong, unc


def auroc(score: np.ndarray, positive: np.ndarray) -> float | None:
    """Area under the ROC curve of `score` ranking positives above negatives (ties count ½)."""
    from scipy.stats import rankdata

    positive = np.asarray(positive, bool)
    n1, n0 = int(positive.sum()), int((~positive).sum())
    if not n1 or not n0:
        return None
    ranks = rankdata(score)
    return float((ranks[positive].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def _accuracy(work: Path) -> dict:
    per_scan: dict = {}
    wrong_all, unc_all = [], []
    seconds = dict.fromkeys(("synth", *METHODS, "eval"), 0.0)
    for preset in PRESETS:
        for seed in SEEDS:
            name = f"{preset}-{seed}"
            t0 = time.perf_counter()
            scan = _synth(work / name, preset, seed)
            seconds["synth"] += time.perf_counter() - t0
            per_scan[name] = {}
            for method in METHODS:
                out = work / f"out-{name}-{method}"
                t0 = time.perf_counter()
                _map(scan, out, method)
                t1 = time.perf_counter()
                per_scan[name][method] = {k: _scores(out, scan).get(k) for k in KEYS}
                seconds[method] += t1 - t0
                seconds["eval"] += time.perf_counter() - t1
            wrong, unc = _wrong_and_uncertainty(work / f"out-{name}-voxeland", scan)
            per_scan[name]["auroc"] = auroc(np.array(unc), np.array(wrong))
            per_scan[name]["wrong/matched"] = f"{sum(wrong)}/{len(wrong)}"
            wrong_all += wrong
            unc_all += unc

    def mean(method: str, key: str) -> float | None:
        vals = [s[method][key] for s in per_scan.values() if s[method][key] is not None]
        return float(np.mean(vals)) if vals else None

    means = {m: {k: mean(m, k) for k in KEYS} for m in METHODS}
    pooled = auroc(np.array(unc_all), np.array(wrong_all))
    vox = means["voxeland"]
    return {
        "scans": len(per_scan),
        "means": means,
        "semantic_auroc_pooled": pooled,
        "instances_matched": len(wrong_all),
        "instances_wrong": int(sum(wrong_all)),
        "targets_met": {
            "point.ap_50 > majority": (vox["point.ap_50"] or 0) > (means["majority"]["point.ap_50"] or 0),
            "point.ap_50 > hard": (vox["point.ap_50"] or 0) > (means["hard"]["point.ap_50"] or 0),
            f"semantic_auroc >= {TARGET_AUROC}": pooled is not None and pooled >= TARGET_AUROC,
            "box.ap_50 >= boxes": (vox["box.ap_50"] or 0) >= (means["boxes"]["box.ap_50"] or 0),
        },
        "per_scan": per_scan,
        "seconds": seconds,
    }


def _frames(scan_dir: Path) -> tuple[object, list[tuple[np.ndarray, np.ndarray]]]:
    from pipelines.io.scan_reader import Scan

    scan = Scan.open(scan_dir)
    return scan, [(f.depth, f.T_world_cam) for f in scan.iter_frames(rgb=False)]


def _speed(scan_dir: Path) -> dict:
    """Integration of the same frames, ours against Open3D's TSDF, alternating rounds (point 3)."""
    import open3d as o3d
    import open3d.core as o3c

    from pipelines.io.config import resolve_config
    from pipelines.objects.inputs import FrameView
    from pipelines.objects.voxels.mapper import VoxelMapper
    from pipelines.objects.voxels.voxels_config import CONFIG, DEFAULT_PRESET
    from pipelines.objects.voxels.voxels_config import PRESETS as VOX_PRESETS

    scan, frames = _frames(scan_dir)
    config = resolve_config(CONFIG, VOX_PRESETS, DEFAULT_PRESET)
    voxel, far = config["voxel_size_m"], config["max_depth_m"]
    K = o3c.Tensor(scan.camera.K, o3c.float64)
    o3d_frames = [
        (o3d.t.geometry.Image(o3c.Tensor(np.nan_to_num(d).astype(np.float32))), o3c.Tensor(np.linalg.inv(T)))
        for d, T in frames
    ]
    state: dict = {}
    capacity = {"blocks": 1024}

    def ours() -> None:
        m = VoxelMapper(config, 1, [], scan=scan)
        for depth, T in frames:
            m.integrate(FrameView(depth, T, np.eye(6), scan.camera))
        state["ours"] = m

    def open3d_tsdf() -> None:
        vbg = o3d.t.geometry.VoxelBlockGrid(
            ("tsdf", "weight"), (o3c.float32, o3c.float32), ((1), (1)), voxel, 16, capacity["blocks"]
        )
        for depth, extrinsic in o3d_frames:
            blocks = vbg.compute_unique_block_coordinates(depth, K, extrinsic, 1.0, far)
            vbg.integrate(blocks, depth, K, extrinsic, 1.0, far)
        state["open3d"] = vbg

    open3d_tsdf()  # warm-up: sizes Open3D's block pool to what the scan needs (no growth while timed)
    capacity["blocks"] = int(1.5 * state["open3d"].hashmap().size()) + 64
    times = alternate({"ours": ours, "open3d": open3d_tsdf}, ROUNDS)
    n = len(frames)
    ms = {k: 1000.0 * median(t.wall_s) / n for k, t in times.items()}
    m = state["ours"]
    occupied = int((m.grid.occupancy() >= config["occupancy_min"]).sum())
    vbg = state["open3d"]
    weight = vbg.attribute("weight").numpy().ravel()
    tsdf = vbg.attribute("tsdf").numpy().ravel()
    surface = int(((weight > 0) & (np.abs(tsdf) < 1.0 / 16)).sum())  # within ½ voxel (truncation: 8 voxels)
    blocks = vbg.hashmap().size()
    o3d_bytes = blocks * 16**3 * 8 + blocks * (3 * 4 + 8)  # tsdf + weight per voxel, key + index per block
    ratio = ms["ours"] / ms["open3d"]
    return {
        "frames": n,
        "resolution": f"{scan.camera.width}x{scan.camera.height}",
        "voxel_size_m": voxel,
        "ms_per_frame": ms,
        "ratio_ours_over_open3d": ratio,
        "target_ratio_met": ratio <= TARGET_RATIO,
        "goal_ratio_met": ratio <= GOAL_RATIO,
        "ours_bytes_per_occupied_voxel": m.grid.nbytes() / max(occupied, 1),
        "ours_occupied_voxels": occupied,
        "ours_mapped_voxels": len(m.grid),
        "open3d_bytes_per_observed_voxel": o3d_bytes / max(int((weight > 0).sum()), 1),
        "open3d_observed_voxels": int((weight > 0).sum()),
        "open3d_bytes_per_surface_voxel": o3d_bytes / max(surface, 1),
        "open3d_surface_voxels": surface,
    }


def run() -> dict:
    work = Path(os.environ.get("SEMMAP_BENCH_VOX_DIR") or tempfile.mkdtemp(prefix="bench_voxels_"))
    t0 = time.perf_counter()
    result = {"accuracy": _accuracy(work)}
    result["speed"] = _speed(work / f"{PRESETS[0]}-{SEEDS[0]}")
    result["load_average"] = os.getloadavg()
    result["bench_seconds"] = time.perf_counter() - t0
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
