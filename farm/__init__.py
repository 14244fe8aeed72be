"""Execution: run a job's task graph on dask, with a journal, verified outputs, resume, renderers and the CLI."""
from __future__ import annotations

from .errors import ClusterError, FarmError, OutputCheckError, TaskInputError
from .executor import RunResult, execute, resume_state
from .journal import Journal, TaskRecord
from .layout import stitch_namespace, state_dir
from .lock import JobLock, LockHeld
from .report import write_report
from .status import JobStatus, NoJobError, format_status, job_status

__all__ = [
    "execute", "RunResult", "resume_state", "Journal", "TaskRecord", "load_spec", "plan_spec",
    "state_dir", "stitch_namespace", "JobLock", "LockHeld",
    "FarmError", "ClusterError", "OutputCheckError", "TaskInputError",
    "job_status", "format_status", "JobStatus", "NoJobError", "write_report",
]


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
