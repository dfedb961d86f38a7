"""Cross-detector visual localization (issue 8's must-show table): a SIFT map, queries from SIFT, ORB,
AKAZE and BRISK keypoints described with SIFT, matched with nn, ratio and coplamatch.

- 7-Scenes red kitchen (`7scenes_redkitchen_1000`): map from frames with index % 20 == 0 (50 keyframes),
  queries from index % 20 == 10 (50 queries, the farthest from any keyframe). Query keypoints are
  literal (their detector's scale and orientation); the SIFT-adapted ones are separate upper-bound rows.
- Synthetic home (home3, 640×480, the same look in both drives): map from the first drive's frames,
  queries from a second drive through the same rooms.

Times are per query (detection to pose, no image decoding), on this machine, in the same run: the
matcher's share and CoplaMatch's added time over the ratio matcher are ratios within the run.
SEMMAP_BENCH_LOC_SYNTH_FRAMES sets the synthetic drives' length (default 80).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from benchmarks.common import require_data

DETECTORS = ("sift", "orb", "akaze", "brisk")
MATCHERS = ("nn", "ratio", "coplamatch")
SYNTH_FRAMES = int(os.environ.get("SEMMAP_BENCH_LOC_SYNTH_FRAMES", 80))
LOOK = ["appearance_seed=0", "texture_size=4096", "distinct_faces=true"]
KEYS = (
    "recall_5cm_5deg",
    "recall_10cm_10deg",
    "localized_rate",
    "median_t_m",
    "time_median_s",
    "match_time_median_s",
)


def _kitchen(tmp: Path) -> tuple[Path, list[str], list[str]]:
    """Every 10th frame imported: the map takes ids % 20 == 0, the queries ids % 20 == 10."""
    from click.testing import CliRunner

    from semmap_cli.main import cli

    src = require_data("7scenes_redkitchen_1000")
    dst = tmp / "kitchen"
    r = CliRunner().invoke(cli, ["import", "7scenes", str(src), str(dst), "--stride", "10", "--link", "-q"])
    if r.exit_code != 0:
        raise RuntimeError(r.output)
    return dst, ["frame_stride=20"], ["frame_stride=20", "frame_offset=10"]


def _synth(tmp: Path) -> tuple[Path, Path]:
    from pipelines.io.config import resolve_config
    from pipelines.synth import synth_stage
    from pipelines.synth.synth_config import PRESETS, SPEC

    sets = [f"frames={SYNTH_FRAMES}", 'poses="exact"', 'detector="none"', "sessions=2", "change=0.0", *LOOK]
    synth_stage.run(
        synth_stage.Inputs(), tmp / "home", resolve_config(SPEC, PRESETS, "home3", overrides=sets), force=True
    )
    return tmp / "home" / "session1", tmp / "home" / "session2"


def _rows(
    map_scan: Path, queries: Path, tmp: Path, map_sets: list[str], query_sets: list[str], adapted: bool
) -> dict:
    from eval.localize import load_prediction, load_truth, score
    from pipelines.io.config import resolve_config
    from pipelines.io.scan_reader import Scan
    from pipelines.localize import build_map_stage, query_stage
    from pipelines.localize.localize_config import BUILD_CONFIG, QUERY_CONFIG

    map_inputs = build_map_stage.Inputs(Scan.open(map_scan))
    build_map_stage.run(map_inputs, tmp / "map", resolve_config(BUILD_CONFIG, overrides=map_sets), force=True)
    truth = load_truth(queries)
    q = Scan.open(queries)
    rows: dict[str, dict] = {}
    variants = [(d, False) for d in DETECTORS] + ([(d, True) for d in DETECTORS[1:]] if adapted else [])
    for det, adapt in variants:
        for matcher in MATCHERS:
            name = f"{det}.{'adapted' if adapt else 'literal'}.{matcher}"
            sets = [
                *query_sets,
                f'detector="{det}"',
                f'matcher="{matcher}"',
                f"adapt_keypoints={str(adapt).lower()}",
            ]
            out = tmp / name
            inputs = query_stage.Inputs(tmp / "map", q)
            query_stage.run(inputs, out, resolve_config(QUERY_CONFIG, overrides=sets), force=True)
            rep = score(load_prediction(out), truth)[0]
            rows[name] = {k: rep[k] for k in KEYS} | {"match_time_share": rep["match_time_share"]}
    for det, adapt in variants:  # CoplaMatch's added time over the ratio matcher, per query
        v = f"{det}.{'adapted' if adapt else 'literal'}"
        copla, ratio = rows[f"{v}.coplamatch"], rows[f"{v}.ratio"]
        copla["added_time_share"] = (copla["match_time_median_s"] - ratio["match_time_median_s"]) / copla[
            "time_median_s"
        ]
    return rows


def _targets(rows: dict) -> dict:
    r5 = {k: v["recall_5cm_5deg"] for k, v in rows.items()}
    out = {
        "sift_sift_r5_ge_0.95": r5["sift.literal.ratio"] >= 0.95 or r5["sift.literal.coplamatch"] >= 0.95,
        "literal_orb_coplamatch_ge_0.60": r5["orb.literal.coplamatch"] >= 0.60,
    }
    for v in sorted({k.rsplit(".", 1)[0] for k in rows if not k.startswith("sift.")}):
        best = max(r5[f"{v}.nn"], r5[f"{v}.ratio"])
        ok = r5[f"{v}.coplamatch"] >= best - 0.02 and (best >= 0.90 or r5[f"{v}.coplamatch"] > best)
        out[f"{v}.coplamatch_matches_or_beats"] = ok
    out["coplamatch_added_time_le_50pct"] = all(
        v["added_time_share"] <= 0.5 for k, v in rows.items() if k.endswith("coplamatch")
    )
    out["median_time_le_150ms"] = {k: v["time_median_s"] <= 0.150 for k, v in rows.items()}
    return out


def _print(title: str, rows: dict) -> None:
    t = Table(title=title, title_justify="left")
    for c in ("query keypoints", "matcher", "R@5cm,5°", "R@10cm,10°", "localized", "median t (m)",
              "time/query (ms)", "match (ms)", "CoplaMatch added"):  # fmt: skip
        t.add_column(c, justify="right")
    for k, v in rows.items():
        det, kind, matcher = k.split(".")
        added = v.get("added_time_share")
        mt = v["median_t_m"]
        t.add_row(
            f"{det} ({kind})", matcher, f"{v['recall_5cm_5deg']:.2f}", f"{v['recall_10cm_10deg']:.2f}",
            f"{v['localized_rate']:.2f}", "—" if mt is None or not np.isfinite(mt) else f"{mt:.3f}",
            f"{1000 * v['time_median_s']:.0f}", f"{1000 * v['match_time_median_s']:.0f}",
            "" if added is None else f"{100 * added:.0f}%",
        )  # fmt: skip
    Console(width=160).print(t)


def run() -> dict:
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    result: dict = {}
    with tempfile.TemporaryDirectory(prefix="semmap-bench-loc-") as d:
        tmp = Path(d)
        scan, map_sets, query_sets = _kitchen(tmp)
        kitchen = _rows(scan, scan, tmp / "k", map_sets, query_sets, adapted=True)
        _print("7-Scenes red kitchen: SIFT map (index % 20 == 0), queries index % 20 == 10", kitchen)
        m, q = _synth(tmp)
        synth = _rows(m, q, tmp / "s", [], [], adapted=False)
        _print(f"synthetic home3: SIFT map from drive 1 ({SYNTH_FRAMES} frames), queries from drive 2", synth)
    result["kitchen"] = kitchen
    result["kitchen_targets"] = _targets(kitchen)
    result["synth"] = synth
    result["synth_targets"] = _targets(synth)
    result["load_average_before_after"] = [round(load0[0], 2), round(os.getloadavg()[0], 2)]
    result["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    return result


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2, default=str))
