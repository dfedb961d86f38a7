"""All-or-nothing output: write into a hidden sibling, rename into place when complete.

A crash, an error, Ctrl-C or SIGTERM inside the block removes the temporary folder (and any parent
folders the block had to create), so no half-written artifact is ever left where a user would look.
Only SIGKILL (or a power loss) can leave one: the sibling names carry the writer's pid, and the next
write of the same folder removes those whose process is gone.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from pipelines.errors import BadInputError

# Signals that would end the process between the two renames of a swap; held off for that moment.
_SWAP_BLOCKED = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def atomic_directory(final: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder that becomes `final` when the block ends without an exception.

    An output location that cannot be written (a file in the way, a read-only file system, no
    permission) is bad input naming it, not an internal error."""
    given = Path(final)
    final = given.absolute()
    if final.exists() and not overwrite:
        raise BadInputError(given, "already exists (use --force to replace it)")
    try:
        created = _make_parents(final.parent)
    except OSError as exc:
        raise _unwritable(given, exc) from None
    remove_leftovers(final)
    tmp = final.parent / _sibling_name(final, "tmp")
    try:
        try:
            tmp.mkdir()
        except OSError as exc:
            raise _unwritable(given, exc) from None
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for d in created:
            _rmdir_if_empty(d)
        raise
    _replace_directory(tmp, final)


def remove_leftovers(final: str | Path) -> None:
    """Remove the `.NAME.tmp-PID-*` and `.NAME.old-PID-*` siblings of `final` whose writer PID is no
    longer running (it was killed mid-write). A live writer's folders stay: it may still be working."""
    final = Path(final).absolute()
    pattern = re.compile(rf"\.{re.escape(final.name)}\.(?:tmp|old)-(\d+)-[0-9a-f]+")
    with suppress(OSError):
        for entry in os.scandir(final.parent):
            m = pattern.fullmatch(entry.name)
            if m and not _pid_alive(int(m.group(1))):
                _remove(Path(entry.path))


def _sibling_name(final: Path, kind: str) -> str:
    return f".{final.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _replace_directory(tmp: Path, final: Path) -> None:
    """Rename tmp to final, moving an existing final aside first; never leaves final missing."""
    if not final.exists():
        tmp.rename(final)
        return
    old = final.parent / _sibling_name(final, "old")
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SWAP_BLOCKED)
    try:
        final.rename(old)
        tmp.rename(final)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    _remove(old)


def _remove(path: Path) -> None:
    """Delete a folder tree, or a file (a replaced DST may have been one); best effort."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with suppress(OSError):
            path.unlink()


def _unwritable(given: Path, exc: OSError) -> BadInputError:
    """The one-line error for an output folder that cannot be created, naming the folder it goes in."""
    where = given.parent
    blocker = next((p for p in (where, *where.parents) if p.is_file()), None)
    if blocker == where:
        problem = f"is a file, not a folder (cannot write {given.name} into it)"
    elif blocker is not None:
        problem = f"cannot be created: {blocker} is a file, not a folder"
    else:
        problem = f"cannot write {given.name} here: {exc.strerror or exc}"
    return BadInputError(where, problem)


def _make_parents(parent: Path) -> list[Path]:
    """Create the missing ancestors of a path; return those this call created, deepest first, for
    cleanup. Another process creating the same folder at the same time (parallel batch workers writing
    beside each other) is no error, and its folder is not ours to remove."""
    missing = []
    p = parent
    while not p.exists():
        missing.append(p)
        p = p.parent
    created: list[Path] = []
    try:
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            created.insert(0, d)
    except OSError:
        for d in created:
            _rmdir_if_empty(d)
        raise
    return created


def _rmdir_if_empty(d: Path) -> None:
    with suppress(OSError):
        d.rmdir()
