"""`semmap report`: Markdown and HTML from a history, the regression exit code, the pictures of each scan
with one run (charts from two), and the HTML rendered by a real browser (headless Chromium from
Debian's package) with its plots, its pictures and its wide tables wrapped to the page."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from datetime import UTC, datetime, timedelta
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from eval.floorplan import HEADLINE_KEYS
from pipelines.runner.history import run_rows
from pipelines.runner.run import ScanRun
from semmap_cli.main import cli

CHROMIUM = shutil.which("chromium")


def scan_run(name: str, f1: float, mae: float, seconds: float, out: Path | None = None) -> ScanRun:
    r = ScanRun(name, f"/scans/{name}", str(out or f"/out/{name}"), time_s=seconds)
    r.metrics = [
        ("eval-floorplan", "walls.f1_50", f1, "fp"),
        ("eval-floorplan", "thickness_mae_m", mae, "fp"),
        ("eval-floorplan", "nees_mean", 2.0 + f1, "fp"),
        ("floorplan", "time_s", seconds, "fp0"),
    ]
    return r


@pytest.fixture
def history(tmp_path: Path) -> Path:
    """Three nightly runs of three scans; in the last, scan b's wall F1 falls by 0.1."""
    t0 = datetime(2026, 3, 1, 2, 0, tzinfo=UTC)
    f1 = {"a": [0.90, 0.91, 0.92], "b": [0.80, 0.82, 0.72], "c": [0.70, 0.70, 0.71]}
    tables = [
        run_rows(
            f"run{i}",
            t0 + timedelta(days=i),
            "abc123",
            [scan_run(s, v[i], 0.05, 1.0 + i) for s, v in f1.items()],
        )
        for i in range(3)
    ]
    path = tmp_path / "history.parquet"
    pq.write_table(pa.concat_tables(tables), path)
    return path


# What a scan's output folder holds that the report shows: stage pictures, then evaluation pictures.
PICTURES = ("floorplan/floorplan.png", "objects/objects.png", "eval/floorplan/overlay.png")


@pytest.fixture
def one_run(tmp_path: Path) -> Path:
    """One run of two scans (one with a long name) whose output folders hold their pictures, with every
    headline metric of the floor plan's evaluation: a wide table."""
    results = []
    for k, name in enumerate(["home3", "a-long-scan-name-from-the-nightly-set-of-apartments"]):
        out = tmp_path / "batch" / name
        for i, rel in enumerate(PICTURES):
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            img = np.full((120, 160, 3), 255, np.uint8)
            cv2.rectangle(img, (20, 20), (140, 100), (40 * i, 120, 200), -1)
            cv2.imwrite(str(out / rel), img)
        r = scan_run(name, 0.9 - 0.1 * k, 0.05, 2.0, out)
        r.metrics += [("eval-floorplan", key, 0.5, "fp") for key in HEADLINE_KEYS]
        results.append(r)
    path = tmp_path / "history.parquet"
    pq.write_table(run_rows("run0", datetime(2026, 3, 1, 2, 0, tzinfo=UTC), "abc123", results), path)
    return path


def report(*args: object) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["report", *map(str, args)])
    return result.exit_code, result.output


def test_report_writes_markdown_html_and_plots_and_flags_the_regression(
    history: Path, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    code, text = report(history, out, "--fail-on-regression", 0.02, "--json")
    assert code == 3, text
    regs = json.loads(text)["regressions"]
    assert [(r["scan"], r["metric"]) for r in regs] == [("b", "walls.f1_50")]
    assert regs[0]["worse"] == pytest.approx(0.10)
    md = (out / "report.md").read_text()
    assert "**1 regression(s).**" in md and "| b | eval-floorplan | walls.f1_50 | 0.82 | 0.72 | 0.1 |" in md
    plotted = sorted(p.name for p in out.glob("*.png"))
    present = [k for k in HEADLINE_KEYS if k in ("walls.f1_50", "thickness_mae_m", "nees_mean")]
    assert plotted == sorted(
        [*(f"eval-floorplan__{k.replace('.', '_')}.png" for k in present), "time_per_stage.png"]
    )
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(plotted)
    assert report(history, out, "--fail-on-regression", 0.2)[0] == 0  # within the tolerance
    assert report(history, out)[0] == 0  # no alarm asked for


def test_one_run_gives_tables_and_the_scans_pictures_not_one_dot_charts(
    one_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    assert report(one_run, out)[0] == 0
    assert list(out.glob("*.png")) == []  # no chart over a single run
    md = (out / "report.md").read_text()
    assert "## Pictures of the latest run" in md and "### home3" in md
    assert "| scan | eval-detections" not in md and "| home3 | 0.9 |" not in md
    html = (out / "report.html").read_text()
    links = re.findall(r"<img src='([^']+)'", html)
    assert len(links) == 2 * len(PICTURES)
    assert all((out / link).resolve().is_file() for link in links)  # relative to the report's folder
    assert [Path(link).relative_to("../batch/home3").as_posix() for link in links[-len(PICTURES) :]] == list(
        PICTURES
    )
    assert "charts over runs start with the second" in html


def test_a_history_without_output_folders_still_reports(history: Path, tmp_path: Path) -> None:
    """Histories written before the `out` column: the pictures section says so, nothing fails."""
    old = pq.read_table(history).drop(["out"])
    pq.write_table(old, history)
    out = tmp_path / "report"
    assert report(history, out)[0] == 0
    assert "the history does not record its output" in (out / "report.md").read_text()


needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (`make test` installs Debian's package as root)"
)
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync"]  # fmt: skip
# Injected into a copy of the page: what the browser laid out, as attributes of <body> for --dump-dom.
PROBE = """<script>window.addEventListener('load', () => {
  const b = document.body, tables = [...document.querySelectorAll('table')];
  b.dataset.imagesLoaded = [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;
  b.dataset.tablesOverflowing = tables.filter(t => t.scrollWidth > t.clientWidth + 1).length;
  b.dataset.pageOverflow = document.documentElement.scrollWidth > window.innerWidth ? 1 : 0;
  b.dataset.wrappedHeaders = [...document.querySelectorAll('th')].filter(
    h => h.getClientRects().length && h.getBoundingClientRect().height > 30).length;
});</script>"""


@needs_chromium
def test_one_run_report_in_chromium_shows_its_pictures_and_wraps_its_wide_tables(
    one_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    assert report(one_run, out)[0] == 0
    probe = out / "probe.html"
    probe.write_text((out / "report.html").read_text().replace("</body>", PROBE + "</body>"))
    dom = subprocess.run(
        [CHROMIUM, *CHROMIUM_FLAGS, "--window-size=900,1600", "--virtual-time-budget=5000", "--dump-dom",
         probe.as_uri()],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout  # fmt: skip
    body = dict(re.findall(r'data-([a-z-]+)="(\d+)"', re.search(r"<body[^>]*>", dom).group(0)))
    assert body["images-loaded"] == str(2 * len(PICTURES)), body
    assert body["tables-overflowing"] == "0" and body["page-overflow"] == "0", body
    assert int(body["wrapped-headers"]) > 0, body  # the wide table fit by wrapping, not by scrolling
    shot = tmp_path / "shot.png"
    page = (out / "report.html").as_uri()
    subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, "--window-size=900,1600", f"--screenshot={shot}", page],
                   check=True, capture_output=True, timeout=120)  # fmt: skip
    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (1600, 900)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    assert ((hsv[..., 1] > 120) & (hsv[..., 2] > 80)).mean() > 0.01  # the pictures' colour on a grey page


@needs_chromium
def test_html_report_renders_in_headless_chromium_with_its_plots(history: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert report(history, out)[0] == 0
    shot = tmp_path / "shot.png"
    subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         "--window-size=1200,2400", f"--screenshot={shot}", (out / "report.html").as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (2400, 1200)
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    assert gray.std() > 20 and (gray < 100).mean() > 0.005  # text, tables and axes drawn on white
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    coloured = (hsv[..., 1] > 120) & (hsv[..., 2] > 80)  # the plots' lines and bars; the page is greyscale
    assert coloured.mean() > 0.01, coloured.mean()
    blue = np.abs(hsv[..., 0].astype(int) - 102) < 6  # matplotlib's tab:blue bars (hue ≈ 102 of 180)
    assert (coloured & blue).mean() > 0.005


def test_a_further_entry_of_an_evaluation_shows_that_evaluations_headline(tmp_path: Path) -> None:
    """`eval-objects-voxels` (a second entry of eval-objects, example_data/pipeline_full.toml) gets the
    same columns as eval-objects: its headline keys, not every metric of its report."""
    from eval.objects import HEADLINE_KEYS as OBJECT_KEYS

    r = ScanRun("home3", "/scans/home3", "/out/home3", time_s=1.0)
    extra = [("counts.map", 7.0), ("per_class.chair.ap_25", 0.4), ("fragment_rate", 0.1)]
    for entry in ("eval-objects", "eval-objects-voxels"):
        r.metrics += [(entry, key, 0.5, "fp") for key in OBJECT_KEYS]
        r.metrics += [(entry, key, value, "fp") for key, value in extra if key not in OBJECT_KEYS]
    path = tmp_path / "history.parquet"
    pq.write_table(run_rows("run0", datetime(2026, 3, 1, 2, 0, tzinfo=UTC), "abc123", [r]), path)
    assert report(path, tmp_path / "report")[0] == 0
    md = (tmp_path / "report" / "report.md").read_text()
    header = "| scan | " + " | ".join(OBJECT_KEYS) + " |"
    for entry in ("eval-objects", "eval-objects-voxels"):
        assert f"## {entry}\n\n{header}\n" in md
