"""Resolving a task's paths against the output directory, refusing any that escape it."""
from __future__ import annotations

import functools
import os

from ..errors import TaskInputError

__all__ = ["output_path", "input_path"]


def output_path(root: str, rel: str) -> str:
    """``root/rel``; a path that leaves ``root`` (absolute, or through '..' or a link) is refused."""
    full = os.path.realpath(os.path.join(root, rel))
    base = _real(root)
    if os.path.isabs(rel) or os.path.commonpath([full, base]) != base:
        raise TaskInputError(rel, f"output path escapes the output directory {root}")
    return full


@functools.lru_cache(maxsize=64)
def _real(root: str) -> str:
    return os.path.realpath(root)  # a job's root does not move while it runs; asked once per output


def input_path(root: str, path: str) -> str:
    """Absolute inputs (files the spec names) stay; relative ones are other tasks' outputs."""
    return path if os.path.isabs(path) else output_path(root, path)
