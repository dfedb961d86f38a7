"""Long term of the object-map evaluation (GT with gt/changes.json): changed objects handled and
false removals."""

from __future__ import annotations

import numpy as np

from eval.objects.model import AGNOSTIC_IOU, MapObjects, TruthObjects
from pipelines.core.boxes3d import iou_matrix, points_in_box


def longterm(
    active: MapObjects,
    removed: MapObjects,
    truth: TruthObjects,
    changes: list[dict],
    match: np.ndarray,
    labels: list[str],
    margin: float,
    min_seen_px: float = 0.0,
) -> dict:
    """Changed objects handled and false removals (module docstring; exact rules in docs/eval-objects.md).

    `match` is the class-agnostic matching of the active map to the truth (agnostic_level). A change
    whose old place the session saw in fewer than `min_seen_px` pixels (at 640×480; the change's
    `old_place_seen_px`, scaled to it by the caller, when changes.json has it) is unobservable: no map
    could notice it, so it is counted apart and not in the rates.
    """
    in_set = set(labels)
    free = match < 0  # active map objects that stand for no current object
    matched = np.zeros(len(truth), bool)
    matched[match[match >= 0]] = True
    row = {int(i): j for j, i in enumerate(truth.instance.tolist())}

    def stale(old_centre: list[float]) -> int:
        """Free active map objects whose box, grown by `margin`, holds the old centre."""
        c = np.asarray(old_centre, float)[None]
        return sum(
            bool(points_in_box(c, active.centre[i], active.size[i] + 2 * margin, active.yaw[i])[0])
            for i in np.flatnonzero(free)
        )

    counts = {"moved": [0, 0, 0], "removed": [0, 0, 0]}  # objects, handled, stale map objects
    unobservable = 0
    for ch in changes:
        kind = ch.get("change")
        if kind not in counts or ch.get("label") not in in_set:
            continue
        if ch.get("old_place_seen_px", np.inf) < min_seen_px:
            unobservable += 1
            continue
        n_stale = stale(ch["old_centre"])
        ok = n_stale == 0
        if kind == "moved":
            j = row.get(int(ch["instance"]))
            if j is not None and truth.counted[j]:  # seen enough at its new place: must be mapped there
                ok = ok and bool(matched[j])
        c = counts[kind]
        c[0], c[1], c[2] = c[0] + 1, c[1] + int(ok), c[2] + n_stale
    changed_ids = {int(ch["instance"]) for ch in changes if ch.get("change") in ("moved", "added")}
    unchanged = truth.counted & ~np.isin(truth.instance, list(changed_ids))
    added = truth.counted & np.isin(
        truth.instance, [int(ch["instance"]) for ch in changes if ch.get("change") == "added"]
    )
    was_mapped = np.zeros(len(truth), bool)
    if len(removed) and len(truth):
        was_mapped = (iou_matrix(removed.tuples(), truth.tuples()) >= AGNOSTIC_IOU).any(axis=0)
    falsely = unchanged & ~matched & was_mapped
    n_changed = counts["moved"][0] + counts["removed"][0]
    n_handled = counts["moved"][1] + counts["removed"][1]

    def rate(a: int, b: int) -> float | None:
        return a / b if b else None

    return {
        "changed_handled": rate(n_handled, n_changed),
        "false_removals": rate(int(falsely.sum()), int(unchanged.sum())),
        "moved_handled": rate(counts["moved"][1], counts["moved"][0]),
        "removed_handled": rate(counts["removed"][1], counts["removed"][0]),
        "added_mapped": rate(int((added & matched).sum()), int(added.sum())),
        "changed": n_changed,
        "handled": n_handled,
        "moved": counts["moved"][0],
        "handled_moved": counts["moved"][1],
        "removed": counts["removed"][0],
        "handled_removed": counts["removed"][1],
        "stale": counts["moved"][2] + counts["removed"][2],
        "unchanged": int(unchanged.sum()),
        "falsely_removed": int(falsely.sum()),
        "added": int(added.sum()),
        "unobservable": unobservable,
    }
