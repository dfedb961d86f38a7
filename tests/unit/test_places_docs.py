"""docs/places.md lists every configuration key of `semmap places` and `eval places` with its default."""

from __future__ import annotations

import json
from pathlib import Path

from pipelines.places.places_config import SIM_CONFIG

DOC = Path(__file__).resolve().parents[2] / "docs" / "places.md"


def test_every_key_is_documented_with_its_default() -> None:
    text = DOC.read_text()
    for key, param in SIM_CONFIG.items():
        assert f"| `{key}` | `{json.dumps(param.default)}` |" in text, key
