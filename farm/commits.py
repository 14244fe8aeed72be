"""Completion recorded where the work is done: each worker process's own append-only commit file.

A worker appends one line when it starts a task (``start``) and one when the
task's outputs are verified and in place (``done``) to
``state_dir/commits/<host>-<pid>.jsonl``, each written at once (fsynced at
most every :data:`SYNC_INTERVAL` seconds, as the journal is). One process writes each
file, every line in a single ``write`` on an ``O_APPEND`` descriptor, so
threads of one worker never interleave and a killed writer leaves at worst a
half line at the end (skipped on reading). The driver tails these files
instead of fetching results over dask, and on resume it adopts records the
journal missed (the driver died, or was interrupted, after the work was done).

Example
-------
>>> import tempfile
>>> d = tempfile.mkdtemp()
>>> append_start(d, "probe.001", 1, "w1")
>>> append_commit(d, Done(time=1.0, task="probe.001", attempt=1, worker="w1", start=0.5, end=1.0))
>>> [(r.task, r.attempt) for r in read_commits(d)]
[('probe.001', 1)]
"""
from __future__ import annotations

import json
import os
import re
import socket
import threading
import time
from dataclasses import dataclass

from .events import Done, Event, EventError
from .layout import COMMITS_DIR

__all__ = ["Started", "append_start", "append_commit", "read_commits", "CommitTail", "commit_file",
           "remove_dead_writers"]

_HOST = re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname())[:40] or "host"
_FILE = re.compile(r"^(?P<host>[A-Za-z0-9_-]+)-(?P<pid>\d+)\.jsonl$")


@dataclass(frozen=True)
class Started:
    """A worker began running ``task`` (this attempt): a task lost with its worker after this counts."""

    time: float
    task: str
    attempt: int
    worker: str | None
    run: str | None = None


def commit_file(state_dir: str, pid: int | None = None) -> str:
    """This process's commit file (``state_dir/commits/<host>-<pid>.jsonl``)."""
    return os.path.join(state_dir, COMMITS_DIR, f"{_HOST}-{os.getpid() if pid is None else pid}.jsonl")


_sync = getattr(os, "fdatasync", os.fsync)  # the appended data and the file's new size; not its times

#: Seconds between fsyncs of a commit file, as for the journal (0: every record). Every record is
#: written at once, so a killed worker or driver loses nothing; only a crash of the machine itself
#: can lose the last fraction of a second — and then the outputs' own data, which no writer fsyncs,
#: is as much at risk, so adoption verifies the outputs (size, checksum, decode) and the lost task is
#: redone. Measured here, an fsync per record cost 2–5 ms, more than a trivial task itself.
SYNC_INTERVAL = 0.5
_synced: dict[str, float] = {}
_pending: set[str] = set()
_sync_lock = threading.Lock()


def _sync_path(path: str) -> None:
    with _sync_lock:
        _pending.discard(path)
        _synced[path] = time.monotonic()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    except FileNotFoundError:
        return
    try:
        _sync(fd)
    finally:
        os.close(fd)


def _append(state_dir: str, line: dict, sync: bool) -> None:
    path = commit_file(state_dir)
    data = (json.dumps(line, separators=(",", ":"), default=_jsonable) + "\n").encode("utf-8")
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except FileNotFoundError:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        os.write(fd, data)  # one write per line: threads of this worker never interleave
    finally:
        os.close(fd)
    if not sync:
        return
    with _sync_lock:
        due = time.monotonic() - _synced.get(path, 0.0) >= SYNC_INTERVAL
        later = not due and path not in _pending
        if later:
            _pending.add(path)
    if due:
        _sync_path(path)
    elif later:  # the last records of a burst are synced shortly after it, by a timer
        timer = threading.Timer(SYNC_INTERVAL, _sync_path, (path,))
        timer.daemon = True
        timer.start()


def _jsonable(value):
    """Task metadata may hold numpy scalars or arrays; anything else unknown becomes its text."""
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def append_start(state_dir: str, task: str, attempt: int, worker: str | None, run: str | None = None) -> None:
    """Record that this worker began ``task`` (flushed, not fsynced: only a machine crash loses it).
    ``run`` names the driver's submission, so a record is never taken for another run's."""
    _append(state_dir, {"event": "start", "time": time.time(), "task": task, "attempt": attempt, "worker": worker,
                        "run": run}, sync=False)


def append_commit(state_dir: str, record: Done, run: str | None = None) -> None:
    """Record a finished, verified task (written before the task returns; fsynced within ``SYNC_INTERVAL``)."""
    _append(state_dir, {**record.to_json(), "run": run}, sync=True)


def _parse(line: bytes) -> tuple[str | None, Done | Started] | None:
    try:
        data = json.loads(line)
    except ValueError:
        return None  # a line cut short when its writer died
    if not isinstance(data, dict):
        return None
    run = data.get("run")
    run = run if isinstance(run, str) else None
    if data.get("event") == "start":
        try:
            return run, Started(float(data["time"]), str(data["task"]), int(data["attempt"]), data.get("worker"), run)
        except (KeyError, TypeError, ValueError):
            return None
    try:
        event = Event.from_json({k: v for k, v in data.items() if k != "run"})
    except EventError:
        return None
    return (run, event) if isinstance(event, Done) else None


class CommitTail:
    """Reads what workers appended to the commit files since the last call (whole lines only)."""

    def __init__(self, state_dir: str):
        self.dir = os.path.join(state_dir, COMMITS_DIR)
        self._offsets: dict[str, int] = {}

    def files(self) -> list[str]:
        try:
            return sorted(n for n in os.listdir(self.dir) if _FILE.match(n))
        except FileNotFoundError:
            return []

    def skip_to_end(self) -> None:
        """Start after what the files hold now (a driver reads only what its own run adds)."""
        for name in self.files():
            try:
                self._offsets[name] = os.path.getsize(os.path.join(self.dir, name))
            except FileNotFoundError:
                pass

    def read(self, rescan: bool = True) -> list[tuple[str | None, Done | Started]]:
        """(run, record) for each new record in every commit file; ``rescan`` also looks for files of new workers."""
        names = self.files() if rescan or not self._offsets else list(self._offsets)
        out: list[tuple[str | None, Done | Started]] = []
        for name in names:
            offset = self._offsets.get(name, 0)
            try:
                with open(os.path.join(self.dir, name), "rb") as fh:
                    fh.seek(offset)
                    data = fh.read()
            except FileNotFoundError:
                continue
            end = data.rfind(b"\n") + 1  # a line still being written waits for the next call
            for line in data[:end].splitlines():
                record = _parse(line)
                if record is not None:
                    out.append(record)
            self._offsets[name] = offset + end
        return out


def read_commits(state_dir: str) -> list[Done]:
    """Every completion record the workers of this job committed (oldest first within each file)."""
    return [r for _, r in CommitTail(state_dir).read() if isinstance(r, Done)]


def remove_dead_writers(state_dir: str) -> int:
    """Delete the commit files of dead worker processes on this host (their records are journaled by now)."""
    from .lock import pid_alive

    removed = 0
    for name in CommitTail(state_dir).files():
        m = _FILE.match(name)
        if m and m["host"] == _HOST and not pid_alive(int(m["pid"])):
            try:
                os.unlink(os.path.join(state_dir, COMMITS_DIR, name))
                removed += 1
            except FileNotFoundError:
                pass
    return removed
