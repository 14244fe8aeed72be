"""What runs on a dask worker for one task: the task function, then the checks on its outputs."""
from __future__ import annotations

import os
import socket
import threading
import time
import traceback
from dataclasses import asdict

from .errors import FarmError, OutputCheckError
from . import tasks as task_kinds
from .tasks.paths import output_path
from .verify import check_output, file_record

__all__ = ["run_task", "worker_name", "limit_threads"]


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task, root: str, allow_constant: bool = False, timeout: float | None = None) -> dict:
    """Run ``task`` and verify its outputs; returns the journal's record of it (small).

    With a ``timeout`` a watchdog ends this worker process when the task runs
    too long: a kernel stuck in compiled code cannot be interrupted any other
    way. The nanny starts a fresh worker and the driver counts a failed attempt.
    """
    start = time.time()
    limit_threads()
    log = os.path.join(root, "logs", f"{task.id}.log")
    watchdog = _watchdog(task.id, log, timeout) if timeout else None
    try:
        meta = dict(task_kinds.run(task, root) or {})
        for rel in task.outputs:
            full = output_path(root, rel)
            reason = check_output(full, task.expect, allow_constant=allow_constant or task.kind == "terrain")
            if reason:
                if os.path.exists(full):  # never leave a bad file under a finished frame's name
                    os.replace(full, full + ".bad")
                raise OutputCheckError(rel, reason)
        records = [asdict(file_record(root, rel)) for rel in task.outputs]
        # Inputs a task no longer needs (cube faces after assembly) go only after its outputs verify.
        deleted = 0
        for path in meta.pop("delete", ()):
            try:
                os.unlink(path)
                deleted += 1
            except FileNotFoundError:
                pass
        if deleted:
            meta["deleted"] = deleted
    except BaseException as exc:
        os.makedirs(os.path.dirname(log), exist_ok=True)
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"--- {task.id} failed on {worker_name()} at {time.ctime()}\n")
            fh.write("".join(traceback.format_exception(exc)))
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise TaskFailed(task.id, f"{type(exc).__name__}: {exc}", log, bool(getattr(exc, "retryable", True)),
                         worker_name()) from None
    finally:
        if watchdog is not None:
            watchdog.cancel()
    return {"worker": worker_name(), "start": start, "end": time.time(), "outputs": records, "meta": meta}


def limit_threads() -> int | None:
    """Apply the farm's per-worker thread share to numba in this (task) thread; returns it."""
    from .cluster import THREADS_ENV

    share = os.environ.get(THREADS_ENV)
    if not share:
        return None
    import numba

    n = max(1, min(int(share), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def _watchdog(task_id: str, log: str, seconds: float) -> threading.Timer:
    def expire() -> None:
        os.makedirs(os.path.dirname(log), exist_ok=True)
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"--- {task_id} timed out after {seconds:g} s on {worker_name()} at {time.ctime()}\n")
        os._exit(TIMEOUT_EXIT)

    timer = threading.Timer(seconds, expire)
    timer.daemon = True
    timer.start()
    return timer


#: Exit status of a worker process ended by a task's watchdog.
TIMEOUT_EXIT = 124


class TaskFailed(FarmError):
    """A task raised; the message, the log path and the worker travel back to the driver."""

    def __init__(self, task_id: str, message: str, log: str, retryable: bool = True, worker: str | None = None):
        super().__init__(f"{task_id}: {message}")
        self.task_id, self.message, self.log, self.retryable, self.worker = task_id, message, log, retryable, worker

    def __reduce__(self):
        return (type(self), (self.task_id, self.message, self.log, self.retryable, self.worker))
