"""Drawing helpers every semmap picture shares, and nothing else: legends of colours and markers,
labels placed so they do not overlap, and saving PNG and SVG (with real text) in one call. No method
code lives here, so stages and `eval/` may both import it (docs/artifacts.md, "Pictures")."""

from pipelines.draw.labels import place_labels
from pipelines.draw.legend import Key, legend, save

__all__ = ["Key", "legend", "place_labels", "save"]
