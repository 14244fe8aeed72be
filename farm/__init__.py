"""Execution: run a job's task graph on dask, with a journal, verified outputs, resume, renderers and the CLI.

Names are imported from their modules on first use (PEP 562): validating or
planning a spec loads neither dask nor OpenImageIO.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "errors": ("ClusterError", "FarmError", "OutputCheckError", "TaskInputError"),
    "executor": ("RunResult", "execute", "resume_state"),
    "journal": ("Journal", "TaskRecord"),
    "layout": ("stitch_namespace", "state_dir"),
    "lock": ("JobLock", "LockHeld"),
    "report": ("write_report",),
    "status": ("JobStatus", "NoJobError", "format_status", "job_status"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names] + ["load_spec", "plan_spec"]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'farm' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def load_spec(path):
    """``jobs.load_spec`` with the farm's renderer registry."""
    from jobs import load_spec as _load

    from .renderers import RENDERERS

    return _load(path, RENDERERS)


def plan_spec(path):
    """(spec, graph) of a spec file."""
    from jobs import plan

    spec = load_spec(path)
    return spec, plan(spec)
