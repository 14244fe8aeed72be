"""The journal: the truth about a job, on disk, in its output directory.

An append-only JSON-lines file, written by the one process that drives the
job and flushed at every event, so a crash leaves at worst a half line at the
end (ignored on reading). Replaying it gives each task's last state, its
attempts, worker, times and output files with size and checksum.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field

from .verify import FileRecord

__all__ = ["Journal", "TaskRecord", "JOURNAL_NAME", "STATE_DIR"]

STATE_DIR = ".farm"
JOURNAL_NAME = "journal.jsonl"


@dataclass
class TaskRecord:
    """A task's history as the journal tells it."""

    id: str
    state: str = "pending"  # pending | running | done | failed
    attempts: int = 0
    worker: str | None = None
    start: float | None = None
    end: float | None = None
    outputs: list[FileRecord] = field(default_factory=list)
    error: str | None = None
    log: str | None = None
    meta: dict = field(default_factory=dict)
    runs: int = 0  # completed executions ever (a finished task that ran twice shows 2)


class Journal:
    """Reads and appends the journal of the job whose output directory is ``root``."""

    def __init__(self, root: str):
        self.root = root
        self.path = os.path.join(root, STATE_DIR, JOURNAL_NAME)
        self._fh = None

    # -- reading ----------------------------------------------------------------------------
    def events(self) -> list[dict]:
        if not os.path.exists(self.path):
            return []
        out = []
        with open(self.path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    continue  # a line cut short by a crash
        return out

    def replay(self) -> dict[str, TaskRecord]:
        records: dict[str, TaskRecord] = {}
        for e in self.events():
            tid = e.get("task")
            if tid is None:
                continue
            r = records.setdefault(tid, TaskRecord(tid))
            kind = e.get("event")
            if kind == "submit":
                r.attempts = e.get("attempt", r.attempts + 1)
                r.state = "running"
            elif kind == "done":
                r.state = "done"
                r.runs += 1
                r.worker, r.start, r.end = e.get("worker"), e.get("start"), e.get("end")
                r.outputs = [FileRecord(**o) for o in e.get("outputs", [])]
                r.meta = e.get("meta", {})
                r.error = None
            elif kind == "failed":
                r.state = "failed"
                r.worker, r.error, r.log = e.get("worker"), e.get("error"), e.get("log")
                r.end = e.get("end", e.get("time"))
            elif kind == "invalid":
                r.state = "pending"
                r.error = e.get("reason")
        # A task submitted but never finished (the driver stopped) is not done.
        for r in records.values():
            if r.state == "running":
                r.state = "pending"
        return records

    # -- writing ----------------------------------------------------------------------------
    #: Seconds between fsyncs. Every event is flushed at once (a crash of the driver loses
    #: nothing); only a crash of the machine itself can lose the last fraction of a second,
    #: and what it loses is redone, never half-kept, because outputs are written atomically.
    SYNC_INTERVAL = 0.5

    def append(self, event: str, **fields) -> None:
        if self._fh is None:
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
            self._fh = open(self.path, "a", encoding="utf-8")
            self._synced = time.monotonic()
        record = {"event": event, "time": time.time(), **fields}
        self._fh.write(json.dumps(record, default=_jsonable) + "\n")
        self._fh.flush()
        if time.monotonic() - self._synced >= self.SYNC_INTERVAL:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "Journal":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _jsonable(value):
    if isinstance(value, FileRecord):
        return asdict(value)
    return str(value)
