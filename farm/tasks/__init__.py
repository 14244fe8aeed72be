"""Task functions by kind: each runs one planned task and writes its outputs atomically.

``TASK_KINDS[task.kind](task, root)`` returns small metadata; outputs are
``task.outputs`` resolved against ``root`` (the job's output directory).
A new kind of task is a module here plus one entry in the table.
"""
from __future__ import annotations

from typing import Callable

from .assemble import run_assemble
from .render import run_render
from .terrain import run_terrain

__all__ = ["TASK_KINDS", "run_terrain", "run_render", "run_assemble"]

TASK_KINDS: dict[str, Callable] = {
    "terrain": run_terrain,
    "render": run_render,
    "assemble": run_assemble,
}
