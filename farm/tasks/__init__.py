"""Task functions by kind: each runs one planned task and writes its outputs atomically.

``run(task, root)`` looks up ``TASK_KINDS[task.kind]`` — "module:function",
imported on first use so a worker loads only the kinds it runs — and returns
small metadata; outputs are ``task.outputs`` resolved against ``root`` (the
job's output directory). A new kind of task is a module here plus one entry.
"""
from __future__ import annotations

import importlib
from typing import Callable

__all__ = ["TASK_KINDS", "task_function", "run"]

TASK_KINDS: dict[str, str] = {
    "terrain": "farm.tasks.terrain:run_terrain",
    "render": "farm.tasks.render:run_render",
    "assemble": "farm.tasks.assemble:run_assemble",
    "probe": "farm.tasks.probe:run_probe",
}


def task_function(kind: str) -> Callable:
    try:
        module, name = TASK_KINDS[kind].split(":")
    except KeyError:
        raise KeyError(f"unknown task kind {kind!r} (known: {', '.join(TASK_KINDS)})") from None
    return getattr(importlib.import_module(module), name)


def run(task, root: str) -> dict:
    return task_function(task.kind)(task, root)
