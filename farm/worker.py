"""What runs on a dask worker for one task: the task function, the checks on its outputs, the commit record."""
from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import threading
import time
import traceback
import uuid

from projections.files import TEMP_MARK

from . import tasks as task_kinds
from .commits import append_commit, append_start
from .errors import FarmError, OutputCheckError
from .events import Done
from .tasks.paths import output_path
from .tasks.qc import TASK_ATTEMPT
from .verify import check_output, file_record

__all__ = ["run_task", "run_attempt", "worker_name", "limit_threads", "is_retryable", "TaskFailed", "dask_setup"]

_HOST = re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname())[:40] or "host"


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task, root: str, allow_constant: bool = False, timeout: float | None = None, *,
             state_dir: str | None = None, attempt: int = 1, fingerprint: str | None = None,
             run: str | None = None) -> dict:
    """Run ``task``, verify its outputs, commit the record of it; returns that record (small).

    A new output that fails verification never displaces a previous good
    file of the same name: the previous file is kept (hard-linked under a
    temporary name) until the new one verifies, and put back if it does not.
    With ``state_dir`` the worker records the start and, once the outputs are
    verified and in place, the completion (``farm.commits``), so the driver
    knows a finished task is finished whatever happens to it or to dask.

    With a ``timeout`` a watchdog ends this worker process when the task runs
    too long: a kernel stuck in compiled code cannot be interrupted any other
    way. The nanny starts a fresh worker and the driver counts a lost attempt.
    """
    start = time.time()
    me = worker_name()
    if state_dir is not None:
        append_start(state_dir, task.id, attempt, me, run)
    limit_threads()
    log = os.path.join(root, "logs", f"{task.id}.log")
    watchdog = _watchdog(task.id, log, timeout) if timeout else None
    kept = _keep_previous(root, task.outputs)
    try:
        token = TASK_ATTEMPT.set(attempt)  # the requeue policy of picture checks reads it
        try:
            meta = dict(task_kinds.run(task, root) or {})
        finally:
            TASK_ATTEMPT.reset(token)
        for rel in task.outputs:
            full = output_path(root, rel)
            reason = check_output(full, task.expect, allow_constant=allow_constant or task.kind == "terrain")
            if reason:
                if os.path.exists(full):  # never leave a bad file under a finished frame's name
                    os.replace(full, full + ".bad")
                raise OutputCheckError(rel, reason)
        records = tuple(file_record(root, rel) for rel in task.outputs)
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
        _restore_previous(kept, task.expect, allow_constant or task.kind == "terrain")
        os.makedirs(os.path.dirname(log), exist_ok=True)
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"--- {task.id} failed on {me} at {time.ctime()}\n")
            fh.write("".join(traceback.format_exception(exc)))
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        text = str(exc).strip()
        raise TaskFailed(task.id, f"{type(exc).__name__}: {text}" if text else type(exc).__name__, log,
                         is_retryable(exc), me) from None
    finally:
        if watchdog is not None:
            watchdog.cancel()
    _drop_previous(kept)
    end = time.time()
    record = Done(time=end, task=task.id, attempt=attempt, worker=me, start=start, end=end, outputs=records,
                  fingerprint=fingerprint, meta=meta)
    if state_dir is not None:
        append_commit(state_dir, record, run)
    return record.to_json()


def run_attempt(task, attempt: int, fingerprint: str | None, root: str, state_dir: str | None,
                allow_constant: bool = False, timeout: float | None = None, run: str | None = None) -> dict | None:
    """``run_task`` with the per-submission values first, as the driver maps it over a batch.

    With a ``state_dir`` the record travels through the commit file, not through dask: nothing is
    returned, so nothing is held on the worker (or lost with it)."""
    record = run_task(task, root, allow_constant, timeout, state_dir=state_dir, attempt=attempt,
                      fingerprint=fingerprint, run=run)
    return None if state_dir is not None else record


def is_retryable(exc: BaseException) -> bool:
    """Whether trying the same task again may succeed.

    An error says so itself (``retryable``); otherwise only transient kinds
    are: running out of memory, timeouts, lost connections, and I/O errors
    other than a missing or forbidden file. A bare ValueError, TypeError or
    KeyError from a task is a bug or bad input: it would fail the same way again.
    """
    flag = getattr(exc, "retryable", None)
    if isinstance(flag, bool):
        return flag
    if isinstance(exc, (MemoryError, TimeoutError, ConnectionError)):
        return True
    if isinstance(exc, OSError):
        return not isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError))
    return False


def _keep_previous(root: str, outputs) -> dict[str, str]:
    """Hard-link each existing output under a temporary name (a dead worker's leftover is cleaned as any other)."""
    kept = {}
    for rel in outputs:
        full = output_path(root, rel)
        if not os.path.exists(full):
            continue
        spare = os.path.join(os.path.dirname(full),
                             f".{os.path.basename(full)}{TEMP_MARK}{_HOST}-{os.getpid()}-keep{uuid.uuid4().hex[:8]}")
        try:
            os.link(full, spare)
        except OSError:  # a file system without hard links: copy
            try:
                shutil.copy2(full, spare)
            except OSError:
                continue
        kept[full] = spare
    return kept


def _restore_previous(kept: dict[str, str], expect, allow_constant: bool) -> None:
    """After a failure: put back each previous output the task replaced, when it was itself good."""
    for full, spare in kept.items():
        try:
            unchanged = os.path.exists(full) and os.path.samefile(full, spare)
            if not unchanged and check_output(spare, expect, allow_constant=allow_constant) is None:
                if os.path.exists(full):
                    os.replace(full, full + ".bad")
                os.replace(spare, full)
        except OSError:
            pass
    _drop_previous(kept)


def _drop_previous(kept: dict[str, str]) -> None:
    for spare in kept.values():
        try:
            os.unlink(spare)
        except FileNotFoundError:
            pass


def dask_setup(worker) -> None:
    """A dask preload for the farm's local workers: Ctrl-C in the terminal reaches the whole process
    group, but only the driver should act on it — it drains, and lets running tasks finish."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to change
        pass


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
