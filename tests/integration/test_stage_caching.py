"""The stages own their caching: import_stage.run and detect_stage.run with a manifest_root (as the
runner calls them) skip a run that is up to date and redo it when its configuration changes, when
forced, or when its output is gone."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pipelines.detections import detect_config, detect_stage
from pipelines.io.config import resolve_config
from pipelines.io.importers import IMPORTERS, import_stage
from pipelines.io.importers.common import ImportOptions
from pipelines.io.scan_format import DETECTIONS_PARQUET
from pipelines.io.scan_reader import Scan
from tests.integration.test_detect import YOLOX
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
        result = detect_stage.run(
            Scan.open(home), model, "yolox", config, manifest_root=out, record={"arch": "yolox"}, **kw
        )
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
