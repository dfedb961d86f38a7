"""Shared fixtures: the real-data folder (../shared/data) and small generated scans."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    return Path(os.environ.get("SEMMAP_DATA_DIR", ROOT.parent / "shared" / "data")).resolve()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Real-data tests skip when ../shared/data is missing, except under SEMMAP_REQUIRE_REAL_DATA=1."""
    if data_dir().is_dir():
        return
    if os.environ.get("SEMMAP_REQUIRE_REAL_DATA") == "1":
        return  # let them run and fail loudly
    skip = pytest.mark.skip(reason=f"real data not found at {data_dir()}")
    for item in items:
        if "real_data" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = data_dir()
    if not d.is_dir():
        pytest.fail(f"SEMMAP_REQUIRE_REAL_DATA=1 but {d} does not exist")
    return d


@pytest.fixture
def tiny_scan(tmp_path: Path) -> Path:
    """A small valid scan folder (8 frames, 64×48) made with the scan writer."""
    from tests.factories import make_scan

    return make_scan(tmp_path / "tiny")
