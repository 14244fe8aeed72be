"""Task functions by kind: each runs one planned task and writes its outputs atomically.

``run(task, root)`` looks up ``TASK_KINDS[task.kind]`` — a lazy
:class:`projections.registry.Registry` of "module:function", imported on first
use so a worker loads only the kinds it runs — and returns small metadata;
outputs are ``task.outputs`` resolved against ``root`` (the job's output
directory). A new kind of task is a module here plus one entry; an unknown
kind raises ``UnknownName`` (not retryable) listing the known ones.

Example
-------
>>> list(TASK_KINDS)
['terrain', 'render', 'assemble', 'probe', 'qc', 'encode', 'deliver']
"""
from __future__ import annotations

from typing import Callable

from projections.registry import Registry

__all__ = ["TASK_KINDS", "task_function", "run"]

TASK_KINDS = Registry("task kind", {
    "terrain": "farm.tasks.terrain:run_terrain",
    "render": "farm.tasks.render:run_render",
    "assemble": "farm.tasks.assemble:run_assemble",
    "probe": "farm.tasks.probe:run_probe",
    "qc": "farm.tasks.qc:run_qc",
    "encode": "farm.tasks.deliver:run_encode",
    "deliver": "farm.tasks.deliver:run_deliver",
})


def task_function(kind: str) -> Callable:
    """The function that runs tasks of ``kind``; ``UnknownName`` for a kind no entry names."""
    return TASK_KINDS[kind]


def run(task, root: str) -> dict:
    return task_function(task.kind)(task, root)
