"""The semmap error family.

Bad input (exit code 2) is always reported as one line naming the offending file and the problem;
internal errors exit 1. The CLI maps these to exit codes; the Python API simply raises them.
"""

from __future__ import annotations

from pathlib import Path


class SemmapError(Exception):
    """Base of every error semmap raises on purpose."""

    exit_code = 1


class BadInputError(SemmapError):
    """The user's input is wrong: one line, naming the file and the problem."""

    exit_code = 2

    def __init__(self, path: str | Path | None, problem: str):
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(problem if path is None else f"{path}: {problem}")

    def __reduce__(self) -> tuple:
        """Rebuilt from its own arguments, so it crosses process boundaries (process pools, dask)."""
        return type(self), (self.path, self.problem)


class ConfigError(BadInputError):
    """A configuration file, preset or --set override is wrong (unknown key, bad type)."""


class BrokenFrameError(BadInputError):
    """One frame of a scan cannot be used (corrupt image, NaN pose, empty depth).

    Stages skip such frames with a warning unless run with --strict.
    """

    def __init__(self, path: str | Path, problem: str, frame: int):
        self.frame = frame
        super().__init__(path, problem)

    def __reduce__(self) -> tuple:
        return type(self), (self.path, self.problem, self.frame)
