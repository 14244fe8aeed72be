"""Atomic file writes for the terrain writers: the shared writer (projections.files), with a
failure to create the file reported as a TerrainFormatError naming it."""
from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator

from projections.files import atomic_path as _atomic_path

from ..errors import TerrainFormatError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` (see projections.files)."""
    try:
        ctx = _atomic_path(path)
        tmp = ctx.__enter__()
    except OSError as exc:
        raise TerrainFormatError(os.fspath(path), f"cannot write: {exc.strerror or exc}") from None
    try:
        yield tmp
    except BaseException as exc:
        if not ctx.__exit__(type(exc), exc, exc.__traceback__):
            raise
    else:
        ctx.__exit__(None, None, None)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
