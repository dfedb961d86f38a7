"""The stages own their caching: import_stage.run and detect_stage.run with a manifest_root (as the
runner calls them) skip a run that is up to date and redo it when its configuration changes, when
forced, or when its output is gone; standalone `semmap detect` keeps its record in SCAN/detect/, outside
the fingerprinted inputs, and skips an unchanged rerun too."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pipelines.detections import detect_config, detect_stage
from pipelines.io.artifacts import fingerprint_inputs, read_manifest
from pipelines.io.config import resolve_config
from pipelines.io.importers import IMPORTERS, import_stage
from pipelines.io.importers.common import ImportOptions
from pipelines.io.scan_format import DETECTIONS_PARQUET
from pipelines.io.scan_reader import Scan
from tests.integration.test_detect import YOLOX, detect, semmap
from tests.integration.test_detect import home as home  # the fixture: a short copy of the example scan
from tests.integration.test_importers import _tum_dataset


def test_import_skips_when_up_to_date(tmp_path: Path) -> None:
    src = _tum_dataset(tmp_path / "rgbd_dataset_freiburg1_rgbonly", depth=False)
    config = resolve_config(IMPORTERS["tum"].CONFIG)
    out, dst = tmp_path / "out", tmp_path / "out" / "scan"

    def run(stride: int, **kw) -> bool:
        inputs = import_stage.Inputs(src, "tum", ImportOptions(stride=stride))
        result = import_stage.run(inputs, dst, config, manifest_root=out, **kw)
        assert result.counts["frames"] > 0 and dst.is_dir()
        return result.skipped

    assert not run(1)
    assert run(1)
    assert not run(2)  # the options changed
    assert not run(2, force=True)
    assert run(2)
    shutil.rmtree(dst)
    assert not run(2)  # the scan is gone


@pytest.mark.real_data
def test_detect_skips_when_up_to_date(home: Path, shared_data: Path, tmp_path: Path) -> None:
    config = resolve_config(detect_config.CONFIG, detect_config.PRESETS)
    model, out = shared_data / YOLOX, tmp_path / "out"

    def run(**kw) -> bool:
        inputs = detect_stage.Inputs(Scan.open(home), model, "yolox")
        result = detect_stage.run(inputs, home, config, manifest_root=out, **kw)
        assert result.counts["frames"] > 0
        return result.skipped

    assert not run()
    assert run()
    assert not run(force=True)
    (home / DETECTIONS_PARQUET).unlink()
    assert not run()  # the detections are gone
    assert run()
    config["score_min"] = config["score_min"] + 0.05
    assert not run()  # the configuration changed


@pytest.mark.real_data
def test_semmap_detect_skips_an_unchanged_rerun(home: Path, shared_data: Path) -> None:
    """`semmap detect SCAN` records its run in SCAN/detect/manifest.json: a rerun with the same model,
    arch, labels, configuration and frames writes nothing, and the record does not change the scan's
    input fingerprint (it is a stage folder); --force redoes the run."""
    table = home / DETECTIONS_PARQUET
    assert detect(home, shared_data).exit_code == 0
    assert read_manifest(home / detect_stage.STAGE)["stage"] == detect_stage.STAGE
    written = table.stat().st_mtime_ns
    again = detect(home, shared_data, "--json")
    assert again.exit_code == 0 and json.loads(again.stdout)["skipped"]
    assert table.stat().st_mtime_ns == written
    assert "up to date, skipped" in detect(home, shared_data).stdout
    forced = detect(home, shared_data, "--force", "--json")
    assert forced.exit_code == 0 and not json.loads(forced.stdout)["skipped"]
    assert table.stat().st_mtime_ns != written
    assert semmap("validate", home).exit_code == 0
    fingerprint = fingerprint_inputs([home])
    shutil.rmtree(home / detect_stage.STAGE)
    assert fingerprint_inputs([home]) == fingerprint  # the record is no input of the stages after detect
