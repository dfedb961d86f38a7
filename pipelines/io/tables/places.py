"""`semmap places`' files in OUT/places/ (docs/artifacts.md, section "places"): places.parquet (one row
per place), the floor plan drawn with every place's category, the views table of `plan-views`, and the
traces of `places simulate` in OUT/places_sim/ that `semmap eval places` judges."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from pipelines.errors import BadInputError
from pipelines.io.tables import FileName, Table

STAGE_DIR = "places"  # OUT/places/

PLACES = Table(
    "places.parquet",
    schema=pa.schema([
        pa.field("place", pa.int32(), nullable=False),
        pa.field("name", pa.string(), nullable=True),
        pa.field("polygon", pa.list_(pa.list_(pa.float64(), 2)), nullable=False),
        pa.field("area_m2", pa.float64(), nullable=False),
        pa.field("category", pa.string(), nullable=True),
        pa.field("probability", pa.float64(), nullable=False),
        pa.field("categories", pa.list_(pa.string()), nullable=False),
        pa.field("probs", pa.list_(pa.float64()), nullable=False),
        pa.field("entropy", pa.float64(), nullable=False),
        pa.field("objects", pa.int32(), nullable=False),
        pa.field("drivers", pa.list_(pa.string()), nullable=False),
    ]),
)  # fmt: skip
SVG, PNG = FileName("floorplan.svg"), FileName("floorplan.png")


VIEWS_SCHEMA = pa.schema([
    pa.field("step", pa.int32(), nullable=False),
    pa.field("t", pa.float64(), nullable=False),
    pa.field("x", pa.float64(), nullable=False),
    pa.field("y", pa.float64(), nullable=False),
    pa.field("yaw", pa.float64(), nullable=False),
    pa.field("pan", pa.float64(), nullable=False),
    pa.field("pan_deg", pa.float64(), nullable=False),
    pa.field("place", pa.int32(), nullable=True),
    pa.field("gain", pa.float64(), nullable=False),
])  # fmt: skip


def views(policy: str) -> Table:
    """`plan-views`' table of a pan policy (default file name of `semmap places plan-views`)."""
    return Table(f"views_{policy}.parquet", schema=VIEWS_SCHEMA)


SIM_STAGE_DIR = "places_sim"  # OUT/places_sim/ of `semmap places simulate`

# One row per policy and path step. `place`: index of the room the robot is in, in the order of the
# simulated scan's gt/layout.json (−1 outside every room); `pred`: the category predicted for that room
# (null: no evidence yet, or outside); `pred_all`: every room's prediction at that step, in that order.
TRACES = Table(
    "traces.parquet",
    schema=pa.schema([
        pa.field("policy", pa.string(), nullable=False),
        pa.field("step", pa.int32(), nullable=False),
        pa.field("t", pa.float64(), nullable=False),
        pa.field("distance", pa.float64(), nullable=False),
        pa.field("place", pa.int32(), nullable=False),
        pa.field("pred", pa.string(), nullable=True),
        pa.field("pred_all", pa.list_(pa.string()), nullable=False),
        pa.field("entropy", pa.float64(), nullable=False),
        pa.field("pan", pa.float64(), nullable=False),
        pa.field("gain", pa.float64(), nullable=False),
    ]),
)  # fmt: skip
_TRACE_NUMBERS = ("t", "distance", "entropy", "pan", "gain")


def _names(index: np.ndarray, categories: np.ndarray) -> np.ndarray:
    """Category names of category indices (−1: None)."""
    return np.where(index >= 0, categories[np.maximum(index, 0)], None)


def write_traces(
    traces: Mapping[str, Mapping[str, np.ndarray]], categories: Sequence[str], folder: Path
) -> Path:
    """Write each policy's trace (`pred`, `pred_all`: indices into `categories`, −1 none) as TRACES."""
    cats = np.asarray(categories, dtype=object)
    cols: dict[str, list] = {name: [] for name in TRACES.schema.names}
    for policy, tr in traces.items():
        n = len(tr["t"])
        cols["policy"] += [policy] * n
        cols["step"] += list(range(n))
        cols["place"] += np.asarray(tr["place"]).tolist()
        cols["pred"] += _names(np.asarray(tr["pred"]), cats).tolist()
        cols["pred_all"] += _names(np.asarray(tr["pred_all"]), cats).tolist()
        for key in _TRACE_NUMBERS:
            cols[key] += np.asarray(tr[key], np.float64).tolist()
    return TRACES.write(cols, folder)


def read_traces(where: Path, *, missing: str = "missing") -> dict[str, dict[str, np.ndarray]]:
    """Each policy's trace of TRACES in folder `where`, in the table's order: `place` (int), `pred`
    (object: name or None), `pred_all` (object, steps × rooms) and the numbers; BadInputError naming the
    file when it is missing, unreadable or its rooms per step differ."""
    table = TRACES.read(where, missing=missing).to_pydict()
    policy = np.asarray(table["policy"], dtype=object)
    widths = {len(row) for row in table["pred_all"]}
    if len(widths) > 1:
        raise BadInputError(TRACES.path(where), f"pred_all lists {sorted(widths)} rooms on different rows")
    width = widths.pop() if widths else 0
    pred_all = np.array(table["pred_all"], dtype=object).reshape(len(policy), width)
    out = {}
    for name in dict.fromkeys(policy):
        rows = np.flatnonzero(policy == name)
        out[str(name)] = {
            "place": np.asarray(table["place"], np.int64)[rows],
            "pred": np.asarray(table["pred"], dtype=object)[rows],
            "pred_all": pred_all[rows],
            **{key: np.asarray(table[key], np.float64)[rows] for key in _TRACE_NUMBERS},
        }
    return out
