"""The journal: the truth about a job, on disk, in its state directory.

An append-only JSON-lines file of typed events (``farm.events``), written by
the one process that drives the job. Every event is flushed at once, so a
crash of the driver leaves at worst a half line at the end; it is skipped on
reading, and the next writer starts on a fresh line so it never glues its
first event to the fragment. ``farm.state.fold`` turns the events into a
job's state; nothing else interprets them.

Example
-------
>>> with Journal(state_dir(root, "flight")) as j:                       # doctest: +SKIP
...     j.append(Submitted(time.time(), "render.0001.main", attempt=1))
>>> fold(Journal(state_dir(root, "flight")).events()).tasks["render.0001.main"].state   # doctest: +SKIP
'running'
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from typing import Iterator

from .errors import FarmError
from .events import Event, EventError
from .layout import JOURNAL_NAME, STATE_DIR
from .verify import FileRecord

__all__ = ["Journal", "JournalError", "TaskRecord", "JOURNAL_NAME", "STATE_DIR"]


class JournalError(FarmError):
    """A journal line that decodes but is not an event (not a crash's half line: a foreign or damaged file)."""

    retryable = False

    def __init__(self, path: str, line: int, message: str):
        super().__init__(f"{path}:{line}: {message}")
        self.path, self.line, self.message = path, line, message

    def __reduce__(self):
        return (type(self), (self.path, self.line, self.message))


class Journal:
    """Reads and appends the journal in ``state_dir`` (``farm.layout.state_dir(root, namespace)``).

    ``skipped`` lists, after reading, the numbers of lines that were cut
    short by a crash (each one event lost, which a resume redoes).
    """

    #: Seconds between fsyncs. Every event is flushed at once (a crash of the driver loses
    #: nothing); only a crash of the machine itself can lose the last fraction of a second,
    #: and what it loses is redone, never half-kept, because outputs are written atomically.
    SYNC_INTERVAL = 0.5

    def __init__(self, state_dir: str):
        self.state_dir = state_dir
        self.path = os.path.join(self.state_dir, JOURNAL_NAME)
        self.skipped: list[int] = []
        self._fh = None
        self._synced = 0.0

    # -- reading ----------------------------------------------------------------------------
    def events(self) -> Iterator[Event]:
        """The journal's events in order, schema-1 lines upgraded; half lines left by a crash are skipped."""
        self.skipped = []
        try:
            fh = open(self.path, encoding="utf-8", errors="replace")
        except FileNotFoundError:
            return
        with fh:
            for n, line in enumerate(fh, start=1):
                if not line.strip():
                    continue
                data = _decode(line)
                if data is None:
                    self.skipped.append(n)
                    continue
                try:
                    yield Event.from_json(data)
                except EventError as exc:
                    raise JournalError(self.path, n, exc.message if not exc.field else str(exc)) from None

    # -- writing ----------------------------------------------------------------------------
    def append(self, event: Event) -> None:
        """Append ``event``, flushed at once (fsynced at most every ``SYNC_INTERVAL`` seconds)."""
        if not isinstance(event, Event):
            raise TypeError(f"expected a farm.events event, got {type(event).__name__}")
        if self._fh is None:
            self._open()
        self._fh.write(json.dumps(event.to_json(), separators=(",", ":"), default=str) + "\n")
        self._fh.flush()
        if time.monotonic() - self._synced >= self.SYNC_INTERVAL:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def _open(self) -> None:
        os.makedirs(self.state_dir, exist_ok=True)
        self._fh = open(self.path, "a+b")
        # A crash can leave a half line at the end: start on a fresh line, or the first event of this
        # writer would be glued to the fragment and lost with it.
        if self._fh.tell() > 0:
            self._fh.seek(-1, os.SEEK_END)
            if self._fh.read(1) != b"\n":
                self._fh.write(b"\n")
        self._fh.close()
        self._fh = open(self.path, "a", encoding="utf-8")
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

    # -- transitional ---------------------------------------------------------------------------
    def replay(self) -> dict[str, "TaskRecord"]:
        """Each task's record as the first executor's resume read it; a thin view of ``farm.state.fold``.

        Goes once the driver resumes from ``fold`` itself.
        """
        from .state import fold

        state = fold(self.events())
        out = {}
        for tid, t in state.tasks.items():
            last = t.last_done
            meta = dict(last.meta) if last is not None else {}
            if last is not None and last.fingerprint is not None:
                meta["fingerprint"] = last.fingerprint
            done = t.state == "done"
            out[tid] = TaskRecord(
                tid, {"done": "done", "failed": "failed"}.get(t.state, "pending"), t.attempts,
                t.worker, last.start if done and last else None, (last.end if done and last else t.failed_at),
                list(last.outputs) if done and last else [], None if done else t.error, t.log,
                meta if done else {}, t.executions)
        return out


@dataclass
class TaskRecord:
    """Transitional: a task's history in the shape the first executor's resume reads (see ``Journal.replay``)."""

    id: str
    state: str = "pending"  # pending | done | failed
    attempts: int = 0
    worker: str | None = None
    start: float | None = None
    end: float | None = None
    outputs: list[FileRecord] = field(default_factory=list)
    error: str | None = None
    log: str | None = None
    meta: dict = field(default_factory=dict)
    runs: int = 0  # completed executions ever (a finished task that ran twice shows 2)


def _decode(line: str) -> dict | None:
    """The JSON object on ``line``, or None for a crash's half line.

    A line a crash cut short and an older writer then continued holds the
    fragment and a whole event after it; the event is recovered.
    """
    try:
        return json.loads(line)
    except ValueError:
        pass
    for marker in ('{"v"', '{"event"'):
        start = line.rfind(marker)
        if start > 0:
            try:
                return json.loads(line[start:])
            except ValueError:
                continue
    return None
