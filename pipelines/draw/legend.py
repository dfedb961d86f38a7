"""A picture's legend from a list of keys, drawn outside the axes so it hides nothing, and the one way
every picture is saved."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import matplotlib

matplotlib.use("Agg")
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Patch


@dataclass(frozen=True)
class Key:
    """One legend entry: a filled area (`patch`), a line, or a marker, with its matplotlib style."""

    label: str
    kind: Literal["patch", "line", "marker"]
    style: dict[str, Any] = field(default_factory=dict)

    def handle(self) -> Patch | Line2D:
        if self.kind == "patch":
            return Patch(label=self.label, **self.style)
        if self.kind == "line":
            return Line2D([], [], label=self.label, **self.style)
        return Line2D([], [], ls="none", label=self.label, **self.style)


def legend(ax: Axes, keys: Iterable[Key], title: str | None = None, inside: str | None = None) -> Legend:
    """Draw the legend of `keys` on `ax`: right of the axes (maps: nothing of the plan is covered), or
    at the matplotlib location `inside` (charts whose corner is free)."""
    handles = [k.handle() for k in keys]
    where = {"loc": inside} if inside else {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0)}
    return ax.legend(handles=handles, title=title, fontsize=8, title_fontsize=8, borderaxespad=0.0, **where)


def save(fig: Figure, *paths: Path, dpi: int = 100) -> None:
    """Save `fig` to every path (format from the suffix), cropped to what is drawn so a legend outside
    the axes is kept; SVG text stays text (searchable, and tests can read the legend)."""
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        for path in paths:
            fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.1)
