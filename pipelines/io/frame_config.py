"""The configuration every stage that reads frames shares, in a module light enough for the CLI to
import at start-up (its help texts and presets list these keys; scan_reader pulls in OpenCV)."""

from __future__ import annotations

from pipelines.io.config import SHARE, Param

DEFAULT_MAX_SKIPPED_SHARE = 0.5

# Included in every frame-reading stage's ConfigSpec (`**READ_CONFIG`) and passed to iter_frames.
READ_CONFIG: dict[str, Param] = {
    "max_skipped_share": Param(
        DEFAULT_MAX_SKIPPED_SHARE,
        "the stage fails (exit 2) when more than this share of the frames it reads are missing or broken,"
        " instead of going on without them (1: never; 0: fail on the first broken frame, like --strict)",
        bounds=SHARE,
    ),
}
