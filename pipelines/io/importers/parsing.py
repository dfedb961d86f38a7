"""Text-file parsing that several format modules share: matrices, per-frame pose files, numbered files.

Every problem is a BadInputError naming the file, except in `read_pose_file`, which returns the
problem so the frame can go through the common broken-frame path instead of failing the import.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pipelines.errors import BadInputError, ConfigError

_BROKEN_POSE = np.full((4, 4), np.nan)


def read_numbers(path: Path, shape: tuple[int, ...], what: str) -> np.ndarray:
    """The whitespace-separated numbers of a text file as an array of `shape` (-1: any row count).

    With a -1 the file must have exactly shape[1] numbers per line; otherwise only the total count
    matters (a 4×4 matrix may be on one line or four). Lines starting with # are comments.
    """
    if not path.is_file():
        raise BadInputError(path, f"missing {what}")
    try:
        values = np.loadtxt(path, dtype=float, comments="#", ndmin=2)
    except ValueError as exc:
        raise BadInputError(path, f"unreadable {what} ({str(exc).splitlines()[0]})") from None
    if -1 in shape:
        if values.shape[1:] != tuple(shape[1:]) or values.size == 0:
            raise BadInputError(path, f"{what} must have {shape[1]} numbers per line, got {values.shape[1]}")
        return values
    if values.size != int(np.prod(shape)):
        raise BadInputError(path, f"{what} must have {int(np.prod(shape))} numbers, got {values.size}")
    return values.reshape(shape)


def read_pose_file(path: Path) -> tuple[np.ndarray, str | None]:
    """A 4×4 pose text file: (pose, None), or (NaN pose, problem) when it is missing or unreadable."""
    try:
        return read_numbers(path, (4, 4), "pose file"), None
    except BadInputError as exc:
        return _BROKEN_POSE.copy(), exc.problem


def numbered_files(folder: Path, pattern: str) -> dict[int, Path]:
    """Files of `folder` whose names fully match `pattern` (one group: the frame number), by number."""
    regex = re.compile(pattern)
    found = {}
    for p in folder.iterdir() if folder.is_dir() else ():
        m = regex.fullmatch(p.name)
        if m:
            found[int(m.group(1))] = p
    return dict(sorted(found.items()))


def config_number(config: dict, key: str, fallback: float) -> float:
    """A numeric CONFIG key whose default None means "from the dataset" (fallback)."""
    value = config[key]
    if value is None:
        return float(fallback)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(None, f"{key} must be a number, got {value!r}")
    return float(value)


def config_vector(config: dict, key: str, n: int) -> np.ndarray:
    """A CONFIG key holding a list of n numbers."""
    value = config[key]
    if len(value) != n or any(isinstance(x, bool) or not isinstance(x, int | float) for x in value):
        raise ConfigError(None, f"{key} must be a list of {n} numbers, got {value!r}")
    return np.asarray(value, dtype=float)
