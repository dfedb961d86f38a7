"""What the procedural generator furnishes rooms with: object classes, their sizes and where they go.

This room→object table is synth's own and stays here: methods must never import it (DESIGN.md:
evaluation would become circular). Sizes are typical real dimensions in metres (width along the
object's x axis, depth along y, height), jittered by ±`jitter` at placement.

Placements: `wall` (back against a wall, x along it), `mount` (hung on a wall at height `z`),
`floor` (free-standing, any yaw), `on` (on top of a supporting object), `beside` (next to a table
or desk, facing it).
"""

from __future__ import annotations

from dataclasses import dataclass

from pipelines.synth.coco_labels import COCO_LABELS


@dataclass(frozen=True)
class ObjectClass:
    size: tuple[float, float, float]
    placement: str
    shape: str = "box"
    support: bool = False  # small objects may be put on it
    z: float = 0.0  # bottom height of wall-mounted objects
    jitter: float = 0.15


def _c(w: float, d: float, h: float, placement: str, **kw: object) -> ObjectClass:
    return ObjectClass((w, d, h), placement, **kw)  # type: ignore[arg-type]


CLASSES: dict[str, ObjectClass] = {
    # COCO classes
    "chair": _c(0.46, 0.5, 0.9, "beside", shape="chair"),
    "couch": _c(1.9, 0.9, 0.85, "wall"),
    "bed": _c(1.5, 2.0, 0.55, "wall", support=True),
    "dining table": _c(1.4, 0.85, 0.75, "floor", shape="table", support=True),
    "toilet": _c(0.4, 0.65, 0.75, "wall"),
    "sink": _c(0.6, 0.45, 0.85, "wall"),
    "tv": _c(1.0, 0.08, 0.6, "mount", z=1.0),
    "refrigerator": _c(0.7, 0.7, 1.8, "wall"),
    "oven": _c(0.6, 0.6, 0.85, "wall"),
    "microwave": _c(0.5, 0.35, 0.3, "on"),
    "toaster": _c(0.3, 0.2, 0.2, "on"),
    "laptop": _c(0.34, 0.24, 0.03, "on"),
    "keyboard": _c(0.45, 0.15, 0.03, "on"),
    "mouse": _c(0.07, 0.11, 0.04, "on"),
    "remote": _c(0.06, 0.18, 0.03, "on"),
    "cell phone": _c(0.075, 0.15, 0.01, "on"),
    "book": _c(0.17, 0.24, 0.04, "on"),
    "clock": _c(0.3, 0.05, 0.3, "mount", z=1.55),
    "vase": _c(0.15, 0.15, 0.3, "on"),
    "potted plant": _c(0.4, 0.4, 0.8, "floor"),
    "cup": _c(0.08, 0.08, 0.1, "on"),
    "bottle": _c(0.07, 0.07, 0.26, "on"),
    "bowl": _c(0.18, 0.18, 0.08, "on"),
    "wine glass": _c(0.07, 0.07, 0.2, "on"),
    "teddy bear": _c(0.3, 0.25, 0.35, "on"),
    "backpack": _c(0.3, 0.2, 0.45, "floor"),
    "suitcase": _c(0.45, 0.25, 0.65, "floor"),
    "toothbrush": _c(0.02, 0.02, 0.18, "on"),
    "hair drier": _c(0.2, 0.1, 0.25, "on"),
    # Outside the COCO label set (the detector's out-of-distribution errors)
    "lamp": _c(0.35, 0.35, 1.6, "floor"),
    "table lamp": _c(0.25, 0.25, 0.45, "on"),
    "shelf": _c(0.8, 0.32, 1.8, "wall", shape="shelf"),
    "cabinet": _c(0.8, 0.45, 0.9, "wall", support=True),
    "nightstand": _c(0.45, 0.4, 0.55, "wall", support=True),
    "desk": _c(1.2, 0.6, 0.75, "wall", shape="table", support=True),
    "wardrobe": _c(1.0, 0.6, 2.0, "wall"),
    "rug": _c(1.6, 1.1, 0.01, "floor"),
    "planter": _c(0.3, 0.3, 0.35, "floor"),
    "flower pot": _c(0.16, 0.16, 0.16, "on"),
    "trash can": _c(0.3, 0.3, 0.4, "floor"),
    "picture frame": _c(0.6, 0.03, 0.45, "mount", z=1.4),
    "bathtub": _c(1.7, 0.75, 0.55, "wall"),
    "washing machine": _c(0.6, 0.6, 0.85, "wall", support=True),
    "monitor": _c(0.55, 0.18, 0.4, "on"),
    "whiteboard": _c(1.5, 0.03, 1.0, "mount", z=0.9),
    "file cabinet": _c(0.45, 0.6, 1.2, "wall", support=True),
    "radiator": _c(0.8, 0.1, 0.6, "mount", z=0.15),
}

# category → [(class, min count, max count)]; objects on supports come after the supports.
ROOM_TABLE: dict[str, list[tuple[str, int, int]]] = {
    "kitchen": [
        ("refrigerator", 1, 1),
        ("oven", 1, 1),
        ("sink", 1, 1),
        ("cabinet", 1, 2),
        ("dining table", 0, 1),
        ("chair", 0, 2),
        ("microwave", 1, 1),
        ("toaster", 0, 1),
        ("bottle", 1, 2),
        ("cup", 1, 2),
        ("bowl", 0, 2),
        ("trash can", 0, 1),
        ("potted plant", 0, 1),
        ("clock", 0, 1),
        ("flower pot", 0, 1),
    ],
    "bedroom": [
        ("bed", 1, 1),
        ("nightstand", 1, 2),
        ("wardrobe", 0, 1),
        ("lamp", 0, 1),
        ("desk", 0, 1),
        ("chair", 0, 1),
        ("table lamp", 0, 1),
        ("book", 0, 2),
        ("clock", 0, 1),
        ("teddy bear", 0, 1),
        ("suitcase", 0, 1),
        ("rug", 0, 1),
        ("tv", 0, 1),
        ("picture frame", 0, 1),
        ("cell phone", 0, 1),
    ],
    "bathroom": [
        ("toilet", 1, 1),
        ("sink", 1, 1),
        ("bathtub", 0, 1),
        ("washing machine", 0, 1),
        ("cabinet", 0, 1),
        ("toothbrush", 0, 1),
        ("hair drier", 0, 1),
        ("bottle", 0, 2),
        ("trash can", 0, 1),
    ],
    "living room": [
        ("couch", 1, 1),
        ("tv", 1, 1),
        ("cabinet", 0, 1),
        ("dining table", 0, 1),
        ("chair", 0, 2),
        ("potted plant", 0, 2),
        ("lamp", 0, 1),
        ("rug", 0, 1),
        ("shelf", 0, 1),
        ("remote", 0, 1),
        ("book", 0, 3),
        ("vase", 0, 1),
        ("clock", 0, 1),
        ("picture frame", 0, 2),
        ("radiator", 0, 1),
    ],
    "dining room": [
        ("dining table", 1, 1),
        ("chair", 2, 4),
        ("cabinet", 0, 1),
        ("vase", 0, 1),
        ("bowl", 0, 2),
        ("cup", 0, 2),
        ("wine glass", 0, 2),
        ("bottle", 0, 1),
        ("potted plant", 0, 1),
        ("picture frame", 0, 1),
    ],
    "office": [
        ("desk", 1, 2),
        ("chair", 1, 2),
        ("laptop", 0, 1),
        ("monitor", 0, 1),
        ("keyboard", 0, 1),
        ("mouse", 0, 1),
        ("shelf", 0, 1),
        ("file cabinet", 0, 1),
        ("book", 0, 3),
        ("cup", 0, 1),
        ("potted plant", 0, 1),
        ("whiteboard", 0, 1),
        ("cell phone", 0, 1),
        ("trash can", 0, 1),
        ("backpack", 0, 1),
    ],
    "corridor": [
        ("potted plant", 0, 1),
        ("picture frame", 0, 2),
        ("cabinet", 0, 1),
        ("planter", 0, 1),
        ("radiator", 0, 1),
        ("backpack", 0, 1),
    ],
    # the large homes' rooms (home_plan.py) use classes other rooms have: the distractor pool of every
    # room, hence every scene of the partition presets, stays as it was (the catalog has no car)
    "closet": [
        ("shelf", 0, 1),
        ("suitcase", 0, 1),
        ("backpack", 0, 1),
    ],
    "pantry": [
        ("shelf", 1, 2),
        ("cabinet", 0, 1),
        ("bottle", 0, 2),
        ("bowl", 0, 1),
    ],
    "laundry": [
        ("washing machine", 1, 2),
        ("sink", 0, 1),
        ("cabinet", 0, 1),
        ("shelf", 0, 1),
        ("bottle", 0, 2),
        ("trash can", 0, 1),
    ],
    "garage": [
        ("shelf", 0, 2),
        ("cabinet", 0, 1),
        ("trash can", 0, 2),
        ("suitcase", 0, 1),
    ],
}

CATEGORIES: tuple[str, ...] = tuple(ROOM_TABLE)


def in_label_set(label: str) -> bool:
    return label in COCO_LABELS
