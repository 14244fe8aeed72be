"""Write a set of files all or nothing.

tgs_interp's scripts and their sidecar belong together: a sidecar that names
scripts of another run, or scripts without their sidecar, send a cluster the
wrong work. :func:`write_all` writes each file through the one atomic writer
(:func:`projections.files.atomic_write_text`, so none is ever half written and
each gets the usual mode, 0666 & ~umask); when one cannot be written, the
files this call already wrote are removed again, the ones it replaced get
their old bytes and mode back, and folders it made are removed.

Example
-------
>>> import os, tempfile
>>> d = tempfile.mkdtemp()
>>> os.mkdir(os.path.join(d, "b.txt"))          # a folder where a file should go: that write fails
>>> try:
...     write_all({os.path.join(d, "a.txt"): ("new", "\\n"), os.path.join(d, "b.txt"): ("new", "\\n")})
... except TgsWriteError as e:
...     print(os.path.basename(e.file), sorted(os.listdir(d)))
b.txt ['b.txt']
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Mapping

from projections.files import atomic_write_bytes, atomic_write_text

from .errors import TgsWriteError

__all__ = ["write_all"]


@dataclass(frozen=True)
class _Before:
    """What a target was before this run: its bytes and mode, or nothing."""

    path: str
    data: bytes | None
    mode: int | None


def _make_dirs(directory: str, made: list[str]) -> None:
    """Create ``directory`` and missing parents, putting each one created at the front of ``made``."""
    missing = []
    d = os.path.abspath(directory)
    while not os.path.lexists(d):
        missing.append(d)
        parent = os.path.dirname(d)
        if parent == d:
            break
        d = parent
    for m in reversed(missing):
        os.mkdir(m)
        made.insert(0, m)


def _snapshot(path: str) -> _Before:
    if os.path.isfile(path):
        with open(path, "rb") as fh:
            data = fh.read()
        return _Before(path, data, os.stat(path).st_mode & 0o7777)
    return _Before(path, None, None)


def _undo(done: list[_Before], made_dirs: list[str]) -> None:
    for before in reversed(done):
        try:
            if before.data is None:
                os.unlink(before.path)
            else:
                atomic_write_bytes(before.path, before.data)
                os.chmod(before.path, before.mode)
        except OSError:
            pass  # best effort: the error being reported matters more
    for d in made_dirs:
        try:
            os.rmdir(d)
        except OSError:
            pass


def write_all(files: Mapping[str | os.PathLike, tuple[str, str]]) -> list[str]:
    """Write ``{path: (text, newline)}`` in order, all or nothing; returns the paths written.

    Raises
    ------
    TgsWriteError
        A folder or file could not be written (``file`` names it); nothing this
        call wrote is left, and every file it replaced is as it was.
    """
    items = [(os.fspath(p), content) for p, content in files.items()]
    made: list[str] = []
    done: list[_Before] = []
    current = ""
    try:
        for p, (text, newline) in items:
            current = p
            _make_dirs(os.path.dirname(os.path.abspath(p)), made)
            before = _snapshot(p)
            atomic_write_text(p, text, newline=newline)
            done.append(before)
    except OSError as e:
        _undo(done, made)
        raise TgsWriteError(current, None, f"cannot write: {e.strerror or e}; nothing of this run was kept") from None
    except BaseException:
        _undo(done, made)
        raise
    return [p for p, _ in items]
