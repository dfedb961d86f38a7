"""What the object-map evaluation works on: the boxes of the map and of the truth, and the
thresholds of the protocol (docs/eval-objects.md)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

OTHER = "other"
NO_INSTANCE = -1  # a sample no prediction covers
BOX_IOUS = (0.25, 0.5)
POINT_IOUS = tuple(float(t) for t in np.round(np.arange(0.5, 0.951, 0.05), 2))  # AP@[0.5:0.95]
AGNOSTIC_IOU = 0.25  # class-agnostic matches: duplicates, class accuracy, long term
FRAGMENT_INSIDE = 0.5  # an unmatched box with this share of its volume inside a matched object: a fragment
SAMPLE_TOL_M = 1e-5  # boxes hold samples this far outside: float32 samples on a box face round both ways


@dataclass
class Boxes:
    """Gravity-aligned oriented boxes (pipelines/core/boxes3d.py) with an instance id and a class each."""

    instance: np.ndarray  # (N,) int64
    label: np.ndarray  # (N,) object: class names
    centre: np.ndarray  # (N, 3) m
    size: np.ndarray  # (N, 3) m, full extents
    yaw: np.ndarray  # (N,) rad

    def __len__(self) -> int:
        return len(self.instance)

    def tuples(self) -> list[tuple]:
        """(centre, size, yaw) per box, the form of pipelines.core.boxes3d."""
        return list(zip(self.centre, self.size, self.yaw.tolist(), strict=True))

    def select(self, rows: np.ndarray):
        """The same kind of table with only `rows` (a mask or indices)."""
        return type(self)(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


@dataclass
class MapObjects(Boxes):
    """Rows of PRED's objects.parquet."""

    score: np.ndarray  # (N,) existence confidence
    active: np.ndarray  # (N,) bool: status == active


@dataclass
class TruthObjects(Boxes):
    """Rows of gt/objects.parquet and whether each counts (in the label set, seen enough)."""

    in_set: np.ndarray  # (N,) bool
    counted: np.ndarray  # (N,) bool


@dataclass
class Truth:
    """What GT holds for this evaluation."""

    root: Path
    labels: list[str]
    objects: TruthObjects
    points: np.ndarray | None  # (S, 3) surface samples of gt/instances.ply, None without it
    point_instance: np.ndarray | None  # (S,) their instance (0: not an object)
    changes: list[dict] | None  # gt/changes.json, None for a first session
    visibility_known: bool
    vga_scale: float  # GT image pixels → pixels at 640×480


def count_labels(labels: np.ndarray) -> dict[str, int]:
    names, n = np.unique(np.asarray(labels, dtype=object).astype(str), return_counts=True)
    return dict(zip(names.tolist(), n.tolist(), strict=True))
