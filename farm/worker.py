"""What runs on a dask worker for one task: the task function, then the checks on its outputs."""
from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import asdict

from .errors import FarmError, OutputCheckError
from .tasks import TASK_KINDS
from .tasks.paths import output_path
from .verify import check_output, file_record

__all__ = ["run_task", "worker_name"]


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task, root: str, allow_constant: bool = False) -> dict:
    """Run ``task`` and verify its outputs; returns the journal's record of it (small)."""
    start = time.time()
    log = os.path.join(root, "logs", f"{task.id}.log")
    try:
        meta = TASK_KINDS[task.kind](task, root) or {}
        for rel in task.outputs:
            reason = check_output(output_path(root, rel), task.expect,
                                  allow_constant=allow_constant or task.kind == "terrain")
            if reason:
                raise OutputCheckError(rel, reason)
        records = [asdict(file_record(root, rel)) for rel in task.outputs]
    except BaseException as exc:
        os.makedirs(os.path.dirname(log), exist_ok=True)
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"--- {task.id} failed on {worker_name()} at {time.ctime()}\n")
            fh.write("".join(traceback.format_exception(exc)))
        if isinstance(exc, (FarmError, KeyboardInterrupt, SystemExit)):
            raise
        raise TaskFailed(task.id, f"{type(exc).__name__}: {exc}", log, bool(getattr(exc, "retryable", True))) from None
    return {"worker": worker_name(), "start": start, "end": time.time(), "outputs": records, "meta": meta}


class TaskFailed(FarmError):
    """A task raised; the message and the log path travel back to the driver."""

    def __init__(self, task_id: str, message: str, log: str, retryable: bool = True):
        super().__init__(f"{task_id}: {message}")
        self.task_id, self.message, self.log, self.retryable = task_id, message, log, retryable

    def __reduce__(self):
        return (type(self), (self.task_id, self.message, self.log, self.retryable))
