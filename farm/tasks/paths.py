"""Resolving a task's paths against the output directory, refusing any that escape it."""
from __future__ import annotations

import os

from ..errors import TaskInputError

__all__ = ["output_path", "input_path"]


def output_path(root: str, rel: str) -> str:
    """``root/rel``; a path that leaves ``root`` (absolute, or through '..') is refused."""
    full = os.path.realpath(os.path.join(root, rel))
    base = os.path.realpath(root)
    if os.path.isabs(rel) or os.path.commonpath([full, base]) != base:
        raise TaskInputError(rel, f"output path escapes the output directory {root}")
    return full


def input_path(root: str, path: str) -> str:
    """Absolute inputs (files the spec names) stay; relative ones are other tasks' outputs."""
    return path if os.path.isabs(path) else output_path(root, path)
