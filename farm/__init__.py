"""Execution: run a job's task graph on dask, with a journal, verified outputs, resume, renderers and the CLI.

Names are imported from their modules on first use (PEP 562): validating or
planning a spec loads neither dask nor OpenImageIO.
"""
from __future__ import annotations

from projections.registry import lazy_exports

_EXPORTS = {
    "errors": ("ClusterError", "FarmError", "OutputCheckError", "TaskInputError"),
    "executor": ("RunResult", "execute", "resume_state"),
    "journal": ("Journal", "TaskRecord"),
    "layout": ("stitch_namespace", "state_dir"),
    "lock": ("JobLock", "LockHeld"),
    "report": ("write_report",),
    "status": ("JobStatus", "NoJobError", "format_status", "job_status"),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
__all__ += ["load_spec", "plan_spec"]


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
