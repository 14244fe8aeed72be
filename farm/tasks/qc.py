"""Picture checks on the farm: the ``qc`` task over a deliverable's frames, and each frame's checks.

The ``qc`` task (planned by ``jobs.deliver``, one per deliverable) runs
``delivery.qc.sequence_checks`` over its frames — ``task.inputs``, the
frame's views in turn (``params["views"]``), ``params["frames"]`` their
numbers, ``params["qc"]`` the settings, ``params["layout"]`` the projection
(a name, ``{"kind": "fisheye", "tilt": 60, "aperture": 180}`` or an
``Assembly``; parameters it lacks are read from the frames' metadata) — and
writes the JSON report atomically: ``task.outputs[0]`` when the plan names
one, else ``qc/<deliverable>.json`` in the job's output folder
(:func:`report_path`). When a check fails and ``qc.block`` is set the task
fails (not retried: the frames would fail again), so every deliverable that
waits on it is blocked and the rest of the job goes on; its report is then
written beside, as ``<name>.failed.json`` (:func:`failed_report_path`): the
output's own name holds only a report the deliverable may go ahead on (the
worker puts back a previous good output when a task fails).

``frame_qc(task, pixels, mask)`` is what the render and assemble tasks call on
the image they deliver: its ``frame_stats`` go into the task's metadata
(``meta["qc"]``, journaled with the task's ``Done``). With
``qc: {requeue: true}`` a frame with problems raises ``FrameQcError`` before
it is written: retryable on the task's first attempt (the farm tries it again,
on another worker when there is one), final after that.
"""
from __future__ import annotations

import contextvars
import os

from ..errors import FrameQcError, QcFailedError, TaskInputError
from .paths import output_path

__all__ = ["run_qc", "frame_qc", "report_path", "failed_report_path", "TASK_ATTEMPT", "QC_DIR"]

#: Where the qc task writes its report when the plan names no output (relative to the job's output folder).
QC_DIR = "qc"
#: The attempt of the task this thread runs (``farm.worker.run_task`` sets it): the requeue policy reads it.
TASK_ATTEMPT: contextvars.ContextVar[int] = contextvars.ContextVar("farm_task_attempt", default=1)


def _settings(task):
    from delivery.errors import DeliverySpecError
    from delivery.qc import QcSettings

    try:
        return QcSettings.coerce(task.params.get("qc"))
    except DeliverySpecError as exc:
        raise TaskInputError(exc.field, exc.message) from None


def frame_qc(task, pixels, mask=None) -> dict:
    """The frame's statistics and problems (``meta["qc"]``); raises ``FrameQcError`` under ``qc.requeue``."""
    from delivery.qc import frame_problems, frame_stats

    qc = _settings(task)
    stats = frame_stats(pixels, qc, mask)
    problems = frame_problems(stats, qc)
    if problems and qc.requeue:
        attempt = TASK_ATTEMPT.get()
        again = attempt <= 1
        raise FrameQcError(task.outputs[0] if task.outputs else task.id,
                           "; ".join(problems) + (" (rendering it again)" if again else
                                                  f" (failed its picture checks again, attempt {attempt})"),
                           retryable=again)
    return {**stats, "problems": problems} if problems else stats


def report_path(task, root: str) -> str:
    """Where the qc task's report goes: its output, else ``qc/<deliverable name>.json``."""
    if task.outputs:
        return output_path(root, task.outputs[0])
    d = task.params.get("deliverable")
    name = getattr(d, "name", None) or (d.get("name") if isinstance(d, dict) else None) or task.id.removeprefix("qc.")
    return output_path(root, f"{QC_DIR}/{name}.json")


def failed_report_path(path: str) -> str:
    """Where a failing report goes: ``qc/dome.json`` → ``qc/dome.failed.json``."""
    stem, ext = os.path.splitext(path)
    return f"{stem}.failed{ext or '.json'}"


def run_qc(task, root: str) -> dict:
    """Run one qc task (see the module docstring); returns small metadata (the checks' numbers)."""
    from delivery.errors import DeliveryInputError, DeliverySpecError
    from delivery.qc import sequence_checks, write_qc_report

    from .paths import input_path

    qc = _settings(task)
    params = task.params
    views = tuple(params.get("views") or ("main",))
    paths = [input_path(root, p) for p in task.inputs]
    if not paths:
        raise TaskInputError("<inputs>", "a qc task needs the frames it checks")
    if len(paths) % len(views):
        raise TaskInputError("<inputs>", f"{len(paths)} frame files are not a whole number of frames of views {views}")
    count = len(paths) // len(views)
    numbers = list(params.get("frames") or range(count))
    if len(numbers) != count:
        raise TaskInputError("<params>", f"{count} frames of files but {len(numbers)} frame numbers")
    linear = params.get("linear")
    reports = {}
    try:
        for k, view in enumerate(views):
            reports[view] = sequence_checks(paths[k::len(views)], None, qc, params.get("layout"), frames=numbers,
                                            linear=linear)
    except DeliveryInputError as exc:
        raise TaskInputError(exc.path, exc.message) from None
    except DeliverySpecError as exc:
        raise TaskInputError(f"<params>.{exc.field}", exc.message) from None
    out = report_path(task, root)
    passed = all(r.passed for r in reports.values())
    data = {"task": task.id, "passed": passed, "views": {v: r.to_json() for v, r in reports.items()}}
    failed = failed_report_path(out)
    if not passed and qc.block:
        write_qc_report(data, failed)
        lines = [f"{v}: {line}" if len(views) > 1 else line for v, r in reports.items() for line in r.failures()]
        more = f" (and {len(lines) - 6} more)" if len(lines) > 6 else ""
        raise QcFailedError(failed, "the frames fail the picture checks: " + "; ".join(lines[:6]) + more)
    write_qc_report(data, out)
    if os.path.exists(failed):  # an earlier run's verdict, no longer true
        os.unlink(failed)
    return {"qc": {"passed": passed, "report": os.path.relpath(out, root).replace(os.sep, "/"),
                   "checks": {f"{v}.{c.name}" if len(views) > 1 else c.name: c.value
                              for v, r in reports.items() for c in r.checks}}}
