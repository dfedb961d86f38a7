"""The object-map evaluation's picture: the map's boxes by outcome over the truth, from above."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from eval.floorplan import GT_FLOORPLAN, load_ground_truth
from eval.objects.model import MapObjects, Truth
from pipelines.core.boxes3d import box_corners
from pipelines.draw import Key, legend

REPORT_FIGURE = "top_view"
OUTCOME_COLOURS = {
    "tp": "#2ca02c",
    "fp": "#d62728",
    "duplicate": "#ff7f0e",
    "fragment": "#bcbd22",
    "ignored": "#1f77b4",
    "unscored": "#9467bd",
}


def _outline(ax, centre: np.ndarray, size: np.ndarray, yaw: float, **style) -> None:
    xy = box_corners(centre, size, yaw)[[0, 1, 2, 3, 0], :2]
    ax.plot(xy[:, 0], xy[:, 1], **style)


def plot_top_view(map_: MapObjects, removed: MapObjects, truth: Truth, outcome: np.ndarray) -> Figure:
    """Predicted boxes (coloured by outcome at IoU 0.5) over the truth (grey; ignore regions dotted),
    the map's removed objects dashed, changed objects' old centres as crosses, and the floor plan's walls
    when GT has gt/floorplan.json."""
    fig = Figure(figsize=(9, 8))
    ax = fig.add_subplot()
    walls = (truth.root / GT_FLOORPLAN).is_file()
    if walls:
        for w in load_ground_truth(truth.root).walls:
            ax.plot(*np.stack([w.start, w.end]).T, color="#666666", lw=max(w.thickness * 20, 1.0), zorder=1)
    gt = truth.objects
    for i in range(len(gt)):
        xy = box_corners(gt.centre[i], gt.size[i], gt.yaw[i])[:4, :2]
        if gt.counted[i]:
            ax.fill(*xy.T, facecolor="#dddddd", edgecolor="#999999", lw=1.5, zorder=2)
        else:
            _outline(ax, gt.centre[i], gt.size[i], gt.yaw[i], color="#aaaaaa", lw=1.0, ls=":", zorder=2)
    for i in range(len(removed)):
        r = removed
        _outline(ax, r.centre[i], r.size[i], r.yaw[i], color="black", lw=0.8, ls="--", zorder=3)
    for i in range(len(map_)):
        m = map_
        _outline(ax, m.centre[i], m.size[i], m.yaw[i], color=OUTCOME_COLOURS[outcome[i]], lw=1.3, zorder=4)
    for ch in truth.changes or []:
        if ch.get("old_centre") is not None:
            ax.plot(*ch["old_centre"][:2], marker="x", color="black", ms=6, zorder=5)
    keys = [Key(k, "line", {"color": c, "lw": 1.3}) for k, c in OUTCOME_COLOURS.items()]
    keys += [
        Key("truth", "patch", {"fc": "#dddddd", "ec": "#999999", "lw": 1.5}),
        Key("ignored truth", "line", {"color": "#aaaaaa", "ls": ":"}),
        Key("removed from the map", "line", {"color": "black", "ls": "--", "lw": 0.8}),
        Key("old centre of a changed object", "marker", {"marker": "x", "color": "black", "ms": 6}),
    ]
    if walls:
        keys.append(Key("wall (truth)", "line", {"color": "#666666", "lw": 3}))  # fmt: skip
    legend(ax, keys, title="map box: outcome")
    ax.set_aspect("equal")
    ax.set_title("object map (colour, outcome at IoU 0.5) over ground truth (grey)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig
