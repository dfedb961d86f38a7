"""Pictures a person can read: every map and plot has a legend of its colours and markers, labels do not
overlap (pipelines/draw), and the places picture names each place's category."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from eval.floorplan import OVERLAY_LEGEND, Plan, Quad, plot_overlay
from eval.localize import plot_cumulative
from eval.places import plot as plot_places
from pipelines.draw import Key, legend, place_labels, save
from pipelines.draw.labels import text_box
from pipelines.floorplan.artifacts import LEGEND as FLOORPLAN_LEGEND
from pipelines.floorplan.artifacts import write_artifacts as write_floorplan
from pipelines.floorplan.fusion import WallFace
from pipelines.floorplan.refine import FloorPlan, PlanOpening, PlanRoom, PlanWall
from pipelines.floorplan.thickness import Thickness
from pipelines.io.tables.objects import ACTIVE, REMOVED
from pipelines.io.tables.objects import PNG as OBJECTS_PNG
from pipelines.objects.artifacts import draw_top_view as draw_objects
from pipelines.objects.artifacts import write_artifacts as write_objects
from pipelines.objects.model import MapObject, entry_names
from pipelines.places.artifacts import PlaceResult, write_pictures
from pipelines.places.geometry import Places


def boxes_of(ax: Axes, labels: list) -> np.ndarray:
    fig = ax.figure
    fig.canvas.draw()
    return np.array([text_box(t, fig.canvas.get_renderer()) for t in labels])


def overlapping(boxes: np.ndarray) -> list[tuple[int, int]]:
    """Pairs of (x0, y0, x1, y1) boxes whose interiors intersect."""
    return [
        (i, j)
        for i, j in itertools.combinations(range(len(boxes)), 2)
        if min(boxes[i, 2], boxes[j, 2]) - max(boxes[i, 0], boxes[j, 0]) > 0.5
        and min(boxes[i, 3], boxes[j, 3]) - max(boxes[i, 1], boxes[j, 1]) > 0.5
    ]


def legend_texts(ax: Axes) -> list[str]:
    leg = ax.get_legend()
    assert leg is not None, "no legend"
    return [t.get_text() for t in leg.get_texts()]


def crowded_axes() -> Axes:
    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot()
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    ax.set_aspect("equal")
    return ax


def test_crowded_labels_do_not_overlap_and_stay_near_their_anchors() -> None:
    """40 labels, half of them piled on two points, the others within a 2 m square."""
    rng = np.random.default_rng(3)
    anchors = np.vstack([np.full((10, 2), 3.0), np.full((10, 2), 3.2), rng.uniform(4, 6, (20, 2))])
    texts = [f"object {i}" for i in range(len(anchors))]
    ax = crowded_axes()
    labels = place_labels(ax, anchors, texts, fontsize=8)
    boxes = boxes_of(ax, labels)
    assert overlapping(boxes) == []
    centres = ax.transData.inverted().transform(
        np.column_stack([boxes[:, [0, 2]].mean(1), boxes[:, [1, 3]].mean(1)])
    )
    assert np.linalg.norm(centres - anchors, axis=1).max() < 4.0  # moved aside, not thrown away
    moved = [a.arrow_patch is not None for a in labels]
    assert moved[0] is False and sum(moved) >= 18  # the pile's first label stays; the others get leaders


def test_labels_beside_markers_leave_the_markers_and_earlier_labels_free() -> None:
    ax = crowded_axes()
    first = place_labels(ax, [[5.0, 5.0]], ["kitchen 90%\nplace 1"], fontsize=12)
    dots = np.array([[5.0, 5.0], [5.1, 5.0], [4.9, 5.1], [5.0, 4.9]])
    labels = place_labels(
        ax, dots, ["chair", "table", "oven", "sink"], fontsize=7, avoid=first, keep_clear=dots
    )
    boxes = boxes_of(ax, first + labels)
    assert overlapping(boxes) == []
    px = ax.transData.transform(dots)
    inside = (px[:, None, 0] > boxes[None, 1:, 0]) & (px[:, None, 0] < boxes[None, 1:, 2])
    inside &= (px[:, None, 1] > boxes[None, 1:, 1]) & (px[:, None, 1] < boxes[None, 1:, 3])
    assert not inside.any()  # no object label hides an object's dot


def test_legend_sits_outside_the_axes_and_save_keeps_it_and_svg_text(tmp_path: Path) -> None:
    ax = crowded_axes()
    ax.plot([0, 10], [0, 10], color="red")
    legend(ax, [Key("diagonal", "line", {"color": "red"}), Key("area", "patch", {"fc": "blue"})])
    fig = ax.figure
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().x0 > ax.get_window_extent().x1
    save(fig, tmp_path / "x.svg", tmp_path / "x.png")
    svg = (tmp_path / "x.svg").read_text()
    assert "diagonal" in svg and "area" in svg
    img = cv2.imread(str(tmp_path / "x.png"))
    assert img.shape[1] > 600  # 6 in at 100 dpi plus the legend beside the axes


def small_plan() -> FloorPlan:
    """Two rooms side by side: four outer walls (one with a window), a shared wall with a door."""
    face = WallFace(0, np.zeros(2), np.zeros(3), np.eye(3), [0.0, 1.0], [0.0, 2.5])
    corners = [((0, 0), (8, 0)), ((8, 0), (8, 4)), ((8, 4), (0, 4)), ((0, 4), (0, 0)), ((4, 0), (4, 4))]
    walls = []
    for i, (a, b) in enumerate(corners):
        w = PlanWall(
            i, np.array(a, float), np.array(b, float), 0.0, 2.5, Thickness(0.12, 0.01, i != 4), face, 9
        )
        walls.append(w)
    walls[4].openings.append(
        PlanOpening(0, 4, "door", np.array([4.0, 1.5]), np.array([4.0, 2.4]), 0.0, 2.0, 5)
    )
    walls[0].openings.append(PlanOpening(1, 0, "window", np.array([1.0, 0]), np.array([2.5, 0]), 0.9, 2.0, 5))
    rooms = [
        PlanRoom(1, np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float), 16.0),
        PlanRoom(2, np.array([[4, 0], [8, 0], [8, 4], [4, 4]], float), 16.0),
    ]
    return FloorPlan(walls, rooms, 0.0, 2.5)


def test_floor_plan_picture_has_its_legend_and_room_ids(tmp_path: Path) -> None:
    write_floorplan(small_plan(), tmp_path)
    svg = (tmp_path / "floorplan.svg").read_text()
    for key in FLOORPLAN_LEGEND:
        assert key.label in svg
    assert "room 1" in svg and "room 2" in svg
    assert (tmp_path / "floorplan.png").stat().st_size > 10_000


def test_floor_plan_overlay_has_a_legend_of_truth_and_prediction() -> None:
    quad = [Quad(np.array([0.0, 0]), np.array([4.0, 0]), 0.0, 2.5, "wall", 0.1)]
    door = [Quad(np.array([1.0, 0]), np.array([2.0, 0]), 0.0, 2.0, "door")]
    room = [np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)]
    fig = plot_overlay(Plan(quad, door, room), Plan(quad, door, room))
    assert legend_texts(fig.axes[0]) == [k.label for k in OVERLAY_LEGEND]


def mapped(instance: int, label: int, xy: tuple[float, float], k1: int, status: str = ACTIVE) -> MapObject:
    probs = np.full(k1, 0.01)
    probs[label] = 1.0
    return MapObject(instance, probs / probs.sum(), 0.8, np.array([*xy, 0.4]), np.array([0.5, 0.4, 0.8]), 0.3,
                     status=status)  # fmt: skip


def test_object_map_legend_names_its_classes_and_labels_do_not_overlap(tmp_path: Path) -> None:
    labels = ["chair", "dining table", "cup", "bottle", "book"]
    k1 = len(labels) + 1
    rng = np.random.default_rng(0)
    objects = [mapped(i, i % 5, tuple(rng.uniform(0, 2, 2)), k1) for i in range(24)]  # a crowded table top
    objects.append(mapped(99, 0, (3.0, 3.0), k1, status=REMOVED))
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    draw_objects(ax, objects, entry_names(labels), walls=False)
    texts = legend_texts(ax)
    assert set(labels) <= set(texts) and "removed (moved away)" in texts and "other" not in texts
    annotations = [t for t in ax.texts if t.get_text() in labels]
    assert len(annotations) == 24 and overlapping(boxes_of(ax, annotations)) == []
    write_objects(tmp_path, objects, labels, [], 1, None)
    assert OBJECTS_PNG.path(tmp_path).stat().st_size > 10_000


def test_places_picture_names_each_place_by_category_with_a_legend(tmp_path: Path) -> None:
    cats = ["kitchen", "bedroom", "bathroom"]
    squares = [np.array([[x, 0], [x + 4, 0], [x + 4, 4], [x, 4]], float) for x in (0, 4, 8)]
    places = Places((1, 2, 3), tuple(squares), (None, None, None))
    results = [
        PlaceResult(np.array([0.9, 0.05, 0.05]), 4, []),
        PlaceResult(np.array([0.2, 0.7, 0.1]), 2, []),
        PlaceResult(np.full(3, 1 / 3), 0, []),
    ]
    walls = np.array([[[0, 0], [12, 0]], [[0, 4], [12, 4]]], float)
    objects_xy = np.array([[1.0, 1.0], [1.1, 1.0], [1.0, 1.1], [5.0, 2.0], [5.1, 2.1], [6, 2]])
    names = ["refrigerator", "oven", "sink", "bed", "lamp", "chair"]
    paths = [tmp_path / "floorplan.svg", tmp_path / "floorplan.png"]
    write_pictures(paths, places, cats, results, walls, objects_xy, names)
    svg = paths[0].read_text()
    body = " ".join(re.findall(r"<text[^>]*>([^<]*)</text>", svg))
    for expected in ("kitchen 90%", "bedroom 70%", "no objects", "place 1", "place 3", "refrigerator"):
        assert expected in body, expected
    for key in ("kitchen", "bedroom", "wall (doors are gaps)", "mapped object"):
        assert key in body
    assert "bathroom" not in body  # no place is one: the legend shows only categories that are drawn
    assert paths[1].stat().st_size > 10_000


@pytest.mark.parametrize("case", ["localize", "places"])
def test_evaluation_plots_have_legends(case: str) -> None:
    if case == "localize":
        fig = plot_cumulative(np.array([0.01, 0.03, np.inf]), np.array([0.5, 2.0, np.inf]))
        assert any("queries" in t for t in legend_texts(fig.axes[-1]))
    else:
        t = np.arange(10.0)
        trace = {"t": t, "place": np.r_[np.zeros(5), np.ones(5)].astype(int),
                 "pred": np.ones(10, int), "true": np.r_[np.zeros(5), np.ones(5)].astype(int)}  # fmt: skip
        fig = plot_places({"mdp": trace, "fixed": trace})
        assert legend_texts(fig.axes[0]) == ["current place right", "current place wrong", "entering a place"]
        assert legend_texts(fig.axes[-1]) == ["mdp", "fixed"]
