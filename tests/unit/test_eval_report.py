"""The one evaluation shape: eval/report.py's Report and write (all or nothing, None as "—"), and the
one empty-input rule of eval/metrics.py as the floor-plan metrics apply it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from eval.floorplan import CONFIG as FLOORPLAN_CONFIG
from eval.floorplan import Plan, Quad, quad_metrics, room_metrics
from eval.floorplan import score as floorplan_score
from eval.metrics import mean_of, prf
from eval.report import Report, default_out, write
from pipelines.io.tables.reports import MATCHES


def _report(out: Path, **kw) -> Report:
    metrics = {"a": {"f1_50": 0.5, "iou_mean": None}, "nan": float("nan")}
    metrics["per_class"] = {"chair": {"ap": 1.0}}
    return Report("demo", metrics, ("a.f1_50",), out, tables=("per_class",), **kw)


def test_write_puts_json_markdown_and_pictures_into_the_folder(tmp_path: Path) -> None:
    out = default_out(tmp_path / "OUT", "demo")
    assert out == tmp_path / "OUT" / "eval" / "demo"
    clean = write(_report(out, figures={"pic": Figure}, notes="a note"))
    assert json.loads((out / "report.json").read_text()) == clean
    assert clean["nan"] is None and clean["a"]["iou_mean"] is None  # NaN and None are null
    md = (out / "report.md").read_text()
    assert "| `a.iou_mean` | — |" in md and "## per_class" in md and "![pic](pic.png)" in md
    assert "a note" in md and (out / "pic.png").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["pic.png", "report.json", "report.md"]


def test_write_puts_the_match_table_into_matches_parquet(tmp_path: Path) -> None:
    rows = [{**dict.fromkeys(MATCHES.schema.names), "element": "wall", "pred": 0, "outcome": "fp"}]
    write(_report(tmp_path, match_table=MATCHES.table(rows)))
    assert MATCHES.read(tmp_path).to_pylist() == MATCHES.table(rows).to_pylist()
    assert "Per-item matches (1): `matches.parquet`." in (tmp_path / "report.md").read_text()


def test_write_is_all_or_nothing(tmp_path: Path) -> None:
    """A picture that fails leaves no report behind, and an older report stays as it was."""

    def broken() -> Figure:
        raise RuntimeError("no picture")

    out = tmp_path / "eval" / "demo"
    with pytest.raises(RuntimeError):
        write(_report(out, figures={"pic": broken}))
    assert not out.exists() and list(tmp_path.iterdir()) == []
    write(_report(out))
    before = (out / "report.json").read_text()
    with pytest.raises(RuntimeError):
        write(_report(out, figures={"pic": broken}))
    assert (out / "report.json").read_text() == before


def test_flat_gives_the_dotted_keys() -> None:
    flat = _report(Path("x")).flat()
    assert flat["a.f1_50"] == 0.5 and flat["per_class.chair.ap"] == 1.0 and flat["nan"] is None


def test_prf_and_mean_of_are_none_with_nothing_to_measure() -> None:
    assert prf(0, 0, 0) == {"precision": None, "recall": None, "f1": None}
    assert prf(0, 0, 3) == {"precision": None, "recall": 0.0, "f1": None}
    assert prf(0, 2, 0) == {"precision": 0.0, "recall": None, "f1": None}
    assert prf(0, 2, 3) == {"precision": 0.0, "recall": 0.0, "f1": 0.0}
    assert prf(1, 1, 2)["f1"] == pytest.approx(2 * 0.5 * (1 / 3) / (0.5 + 1 / 3))
    assert mean_of([]) is None and mean_of([None, 2.0, 4.0]) == 3.0


def _quad(x0: float, x1: float) -> Quad:
    return Quad(np.array([x0, 0.0]), np.array([x1, 0.0]), 0.0, 2.0)


def test_floorplan_elements_follow_the_none_rule() -> None:
    """Nothing predicted and nothing true was 1.0, nothing predicted 0.0 (a made-up value): now None."""
    none, _ = quad_metrics([], [])
    assert {k: none[k] for k in ("precision_50", "recall_50", "f1_50", "iou_mean")} == dict.fromkeys(
        ("precision_50", "recall_50", "f1_50", "iou_mean")
    )
    missed, _ = quad_metrics([], [_quad(0, 2)])
    assert missed["precision_50"] is None and missed["recall_50"] == 0.0 and missed["f1_50"] is None
    assert missed["iou_mean"] is None
    found, _ = quad_metrics([_quad(0, 2)], [_quad(0, 2)])
    assert found["f1_50"] == 1.0 and found["iou_mean"] == pytest.approx(1.0)
    rooms, matches = room_metrics([], [np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)])
    assert matches == []
    assert rooms["rooms"]["precision"] is None and rooms["rooms"]["recall"] == 0.0
    assert rooms["rooms"]["iou_mean"] is None and rooms["angles"]["f1"] is None


def _seg(a: tuple[float, float], b: tuple[float, float], kind: str = "wall", z: tuple = (0.0, 2.0)) -> Quad:
    return Quad(np.array(a, float), np.array(b, float), *z, kind=kind, thickness=0.1)


def test_floorplan_matches_list_every_pair_and_the_unmatched_as_the_counts_say() -> None:
    """A plan with a known answer: matches.parquet's rows give report.json's counts, element by element."""
    box = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float)
    truth = Plan(
        [_seg((0, 0), (4, 0)), _seg((4, 0), (4, 3)), _seg((0, 3), (4, 3))],
        [_seg((1, 0), (2, 0), "door"), _seg((4, 1), (4, 2), "window", (1.0, 1.8))],
        [box, box + np.array([4.0, 0.0])],
    )
    pred = Plan(
        [
            _seg((0, 0.05), (4, 0.05)),  # wall 0, IoU 1, 5 cm off its line
            _seg((10, 10), (12, 10)),  # nowhere: fp
            _seg((4, 0), (4, 1)),  # a third of wall 1: IoU 1/3 (a match at 0.25, not at 0.5)
        ],
        [_seg((8, 0), (9, 0), "window", (1.0, 1.8)), _seg((1, 0), (2, 0), "door")],
        [box],
    )
    cfg = {k: p.default for k, p in FLOORPLAN_CONFIG.items()}
    report, matches = floorplan_score(pred, truth, cfg)
    rows = [(m["element"], m["pred"], m["truth"], m["outcome"]) for m in matches.to_pylist()]
    assert rows == [
        ("wall", 0, 0, "matched"), ("wall", 2, 1, "matched"),
        ("wall", 1, None, "fp"), ("wall", None, 2, "fn"),
        ("door", 1, 0, "matched"),
        ("window", 0, None, "fp"), ("window", None, 1, "fn"),
        ("room", 0, 0, "matched"), ("room", None, 1, "fn"),
    ]  # fmt: skip
    got = matches.to_pylist()
    assert [m["iou"] for m in got[:2]] == pytest.approx([1.0, 1 / 3])
    assert [m["distance_m"] for m in got[:2]] == pytest.approx([0.05, 0.0])
    assert got[7]["iou"] == pytest.approx(1.0) and got[7]["distance_m"] == pytest.approx(0.0)
    for element, key in (("wall", "walls"), ("door", "doors"), ("window", "windows"), ("room", "rooms")):
        mine = [m for m in got if m["element"] == element]
        outcome = [m["outcome"] for m in mine]
        assert outcome.count("matched") + outcome.count("fp") == report[key]["n_pred"]
        assert outcome.count("matched") + outcome.count("fn") == report[key]["n_gt"]
        tp = sum(m["outcome"] == "matched" and (m["iou"] >= 0.5 or element == "room") for m in mine)
        precision = report[key]["precision" if element == "room" else "precision_50"]
        assert precision == pytest.approx(tp / report[key]["n_pred"])
    assert report["walls"]["precision_25"] == pytest.approx(2 / 3)
