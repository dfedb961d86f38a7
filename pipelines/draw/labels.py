"""Labels that do not overlap: each label goes at its anchor when that spot is free, else at the nearest
free offset around it (a greedy search in display space, in the callers' priority order), joined to the
anchor by a thin leader line when moved. A spot's cost: any overlap with labels already placed (avoided
above all), then how many of them its leader line would cross, whether it leaves the axes, and its
distance from the anchor."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Annotation, Text

_PAD_PX = 2.0  # clearance kept around every label
_MARKER_PX = 3.0  # half the size of a point marker kept clear (`keep_clear`)
_OVERLAP_COST = 1e6  # any overlap costs more than a leader crossing every label
_CROSSING_PER_H = 1.5  # a leader crossing a label costs as much as moving this many label heights
_LEADER_SAMPLES = 12  # points along a leader line tested against the labels it might cross
_RINGS = 8  # how far the search goes: up to this many label sizes from the anchor
# A light backing under each label: readable over fills and walls, and a leader line starts at its edge.
_BACKING = {"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75}


def _candidates(w: float, h: float) -> np.ndarray:
    """(K, 2) offsets in display pixels, nearest first: a grid of half label widths and label heights."""
    i, j = np.meshgrid(np.arange(-_RINGS, _RINGS + 1), np.arange(-2 * _RINGS, 2 * _RINGS + 1))
    d = np.stack([i.ravel() * 0.55 * w, j.ravel() * 1.1 * h], axis=1)
    return d[np.argsort(np.hypot(d[:, 0], d[:, 1]), kind="stable")]


def _overlap(boxes: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """(K,) total overlap area of each of `boxes` (K, 4: x0, y0, x1, y1) with all of `placed` (M, 4)."""
    a, b = boxes[:, None, :], placed[None, :, :]
    dx = np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0])
    dy = np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1])
    return (np.clip(dx, 0, None) * np.clip(dy, 0, None)).sum(axis=1)


def _crossings(anchor: np.ndarray, centres: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """(K,) how many of `placed` the leader from `anchor` to each of `centres` (K, 2) runs through,
    judged at points along it (the stretch at the anchor, where its own marker is, left out)."""
    t = np.linspace(0.0, 1.0, _LEADER_SAMPLES)
    pts = anchor + t[None, :, None] * (centres - anchor)[:, None, :]  # (K, S, 2)
    far = np.linalg.norm(pts - anchor, axis=2) > 2 * _MARKER_PX
    x, y = pts[..., 0, None], pts[..., 1, None]
    hit = (x > placed[:, 0]) & (x < placed[:, 2]) & (y > placed[:, 1]) & (y < placed[:, 3])  # (K, S, M)
    return (hit & far[..., None]).any(axis=1).sum(axis=1)


def text_box(label: Text, renderer: Any) -> np.ndarray:
    """(x0, y0, x1, y1) display extent of a label's text alone (an annotation's leader line excluded)."""
    if isinstance(label, Annotation):
        label.update_positions(renderer)  # an annotation's text is only put at its offset when drawn
    return np.asarray(Text.get_window_extent(label, renderer).extents)


def place_labels(
    ax: Axes,
    anchors: np.ndarray | Sequence[Sequence[float]],
    texts: Sequence[str],
    leader: str = "0.35",
    avoid: Sequence[Text] = (),
    keep_clear: np.ndarray | Sequence[Sequence[float]] = (),
    **text_style: Any,
) -> list[Annotation]:
    """Write `texts[i]` near `anchors[i]` (data coordinates) so no two labels overlap, nor any of the
    labels in `avoid` (placed by an earlier call in another style), and each stays in the axes where it
    can; earlier labels keep the best spots. `keep_clear`: points (data coordinates) drawn as markers that
    no label may cover, e.g. the anchors themselves when they are dots (labels then sit beside them).
    Call it once the axes' limits and aspect are final (after drawing everything else). Returns the
    labels (matplotlib annotations)."""
    fig = ax.figure
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)  # a renderer to measure text with (pyplot-free figures have none)
    renderer = fig.canvas.get_renderer()
    ax.apply_aspect()
    frame = ax.get_window_extent(renderer).extents
    to_points = 72.0 / fig.dpi
    placed = np.array([text_box(t, renderer) for t in avoid]).reshape(-1, 4)
    anchors = np.asarray(anchors, dtype=float).reshape(-1, 2)
    dots = np.asarray(keep_clear, dtype=float).reshape(-1, 2)
    if len(dots):
        dots = ax.transData.transform(dots)
        placed = np.vstack([placed, np.hstack([dots - _MARKER_PX, dots + _MARKER_PX])])
    out = []
    for (x, y), body in zip(anchors, texts, strict=True):
        probe = Text(0, 0, body, ha="center", va="center", figure=fig, **text_style)
        ext = probe.get_window_extent(renderer)
        w, h = ext.width + 2 * _PAD_PX, ext.height + 2 * _PAD_PX
        px, py = ax.transData.transform((x, y))
        offsets = _candidates(w, h)
        boxes = np.column_stack([px + offsets[:, 0] - w / 2, py + offsets[:, 1] - h / 2,
                                 px + offsets[:, 0] + w / 2, py + offsets[:, 1] + h / 2])  # fmt: skip
        outside = (boxes[:, 0] < frame[0]) | (boxes[:, 1] < frame[1])
        outside |= (boxes[:, 2] > frame[2]) | (boxes[:, 3] > frame[3])
        centres = np.column_stack([px + offsets[:, 0], py + offsets[:, 1]])
        overlap = _overlap(boxes, placed)
        cost = np.where(overlap > 0, _OVERLAP_COST + overlap, 0.0) + outside
        cost += _crossings(np.array([px, py]), centres, placed) + np.hypot(*offsets.T) / (_CROSSING_PER_H * h)
        k = int(np.argmin(cost))  # the nearest free spot, unless its leader would cross labels
        dx, dy = offsets[k]
        moved = abs(dx) > w / 2 + _MARKER_PX or abs(dy) > h / 2 + _MARKER_PX  # the label left its anchor
        arrow = {"arrowstyle": "-", "lw": 0.5, "color": leader, "shrinkA": 0, "shrinkB": 0} if moved else None
        out.append(
            ax.annotate(
                body, (x, y), xytext=(dx * to_points, dy * to_points), textcoords="offset points",
                ha="center", va="center", arrowprops=arrow, annotation_clip=False, bbox=_BACKING,
                **text_style,
            )
        )  # fmt: skip
        placed = np.vstack([placed, boxes[k]])
    return out
