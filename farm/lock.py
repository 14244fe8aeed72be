"""One driver per job: a lock file in the job's state directory.

``state_dir/lock`` is created with ``O_EXCL`` and holds the driver's pid,
host and start time; the driver touches it while it runs. A second driver of
the same job is refused with :class:`LockHeld` naming the holder. A lock whose
holder is gone — a dead pid on this host, or a lock from another host not
refreshed for :data:`STALE_SECONDS` — is taken over, and the caller is told.

Example
-------
>>> import tempfile
>>> with JobLock(tempfile.mkdtemp()) as lock:
...     lock.took_over is None
True
"""
from __future__ import annotations

import json
import os
import socket
import time
import uuid
from dataclasses import dataclass

from projections.files import pid_alive

from .errors import FarmError
from .layout import LOCK_NAME

__all__ = ["JobLock", "LockHeld", "LockInfo", "pid_alive", "STALE_SECONDS", "REFRESH_SECONDS"]

#: A lock from another host not touched for this long is taken to be a dead driver's.
STALE_SECONDS = 300.0
#: How often a running driver touches its lock.
REFRESH_SECONDS = 30.0


@dataclass(frozen=True)
class LockInfo:
    """Who holds a lock: pid, host, when it started; ``age`` seconds since it was last refreshed."""

    pid: int
    host: str
    start: float
    token: str
    age: float = 0.0

    def describe(self) -> str:
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.start))
        return f"pid {self.pid} on {self.host}, started {started}"


class LockHeld(FarmError):
    """Another live driver runs this job (``path`` is its lock)."""

    retryable = False

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path, self.message = path, message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


def _read(path: str) -> LockInfo | None:
    """The lock's holder; None when there is no lock. A damaged lock reads as a dead holder."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        age = time.time() - os.path.getmtime(path)
    except FileNotFoundError:
        return None
    try:
        d = json.loads(text)
        return LockInfo(int(d["pid"]), str(d["host"]), float(d["start"]), str(d.get("token", "")), age)
    except (ValueError, KeyError, TypeError):
        # Half written by a driver killed between create and write: nobody holds it once it is old.
        return LockInfo(0, socket.gethostname(), 0.0, "", age) if age > 5 else \
            LockInfo(-1, socket.gethostname(), time.time(), "", age)


def _stale(info: LockInfo) -> bool:
    if info.pid == -1:  # being written right now
        return False
    if info.host == socket.gethostname():
        return info.pid <= 0 or not pid_alive(info.pid)
    return info.age > STALE_SECONDS


class JobLock:
    """``with JobLock(state_dir) as lock:`` — held for the block; ``lock.took_over`` describes a stale lock taken."""

    def __init__(self, state_dir: str):
        self.path = os.path.join(state_dir, LOCK_NAME)
        self.took_over: LockInfo | None = None
        self._token = uuid.uuid4().hex
        self._refreshed = 0.0
        self._held = False

    def acquire(self) -> "JobLock":
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        body = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "start": time.time(),
                           "token": self._token}).encode()
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                info = _read(self.path)
                if info is None:
                    continue  # released just now: try again
                if not _stale(info):
                    raise LockHeld(self.path, f"another farm run of this job is running ({info.describe()}); "
                                              "wait for it to finish or stop it first") from None
                if self._take_over(info):
                    self.took_over = info
                continue
            try:
                os.write(fd, body)
                os.fsync(fd)
            finally:
                os.close(fd)
            self._held = True
            self._refreshed = time.monotonic()
            return self
        raise LockHeld(self.path, "could not take the lock (other drivers keep racing for it)")

    def _take_over(self, seen: LockInfo) -> bool:
        """Move the stale lock aside, making sure it is the one judged stale (another taker may have won)."""
        aside = f"{self.path}.stale-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        try:
            os.rename(self.path, aside)
        except FileNotFoundError:
            return False
        moved = _read(aside)
        if moved is not None and (moved.pid, moved.host, moved.token) != (seen.pid, seen.host, seen.token):
            try:  # someone else's fresh lock: put it back unless yet another lock appeared meanwhile
                os.link(aside, self.path)
            except FileExistsError:
                pass
            os.unlink(aside)
            return False
        os.unlink(aside)
        return True

    def refresh(self, force: bool = False) -> None:
        """Touch the lock (so other hosts see the driver alive); cheap enough to call from the driver's loop."""
        now = time.monotonic()
        if self._held and (force or now - self._refreshed >= REFRESH_SECONDS):
            self._refreshed = now
            try:
                os.utime(self.path)
            except FileNotFoundError:
                pass

    def release(self) -> None:
        if not self._held:
            return
        self._held = False
        info = _read(self.path)
        if info is not None and info.token == self._token:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass

    def __enter__(self) -> "JobLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
