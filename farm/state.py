"""A job's state, folded from its journal: the one reader of journals (resume, verify, status, report).

Each task's state is one ``TaskStatus`` value and moves only along
``TRANSITIONS`` (learnt from dask/distributed's scheduler, whose tasks move
through a table of allowed ``(start, finish)`` pairs and whose ``story(key)``
tells a task's life). ``Schedule`` (the driver's state machine) uses the same
table.

States are those of the latest run: a ``RunStarted`` sends what an earlier run
left failed, blocked, lost, invalid or unfinished back to ``pending`` (a resume
redoes it); ``done`` stays done (a resume may still refuse it when its inputs
changed: then it is submitted again and goes ``done → invalid → pending → running``).

Example
-------
>>> from farm.events import RunStarted, Submitted, Failed
>>> st = fold([RunStarted(0.0, "g", "", 1, 1, 1, "h"), Submitted(1.0, "a", 1), Failed(2.0, "a", 1, "boom")])
>>> st.tasks["a"].state, st.counts()["failed"]
('failed', 1)
>>> [(line.event, line.transition) for line in st.story("a")][1:]
[('submit', ('pending', 'running')), ('failed', ('running', 'failed'))]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterable, Literal, get_args

from .errors import FarmError
from .events import Adopted, Blocked, Done, Event, Failed, Invalid, Lost, RunEnded, RunStarted, Submitted, TaskEvent

if TYPE_CHECKING:
    from jobs.graph import TaskGraph

__all__ = ["TaskStatus", "STATUSES", "TRANSITIONS", "IllegalTransition", "check_transition", "fold", "JobState",
           "TaskInfo", "Run", "Execution", "FailedAttempt", "StoryLine"]

TaskStatus = Literal["pending", "queued", "running", "done", "failed", "lost", "blocked", "invalid"]
STATUSES: tuple[TaskStatus, ...] = get_args(TaskStatus)

#: Every allowed (from, to) move, and why it happens.
TRANSITIONS: dict[tuple[TaskStatus, TaskStatus], str] = {
    ("pending", "queued"): "handed to the cluster",
    ("pending", "running"): "submitted (the journal does not tell queued from running)",
    ("pending", "done"): "adopted: a worker's commit found and verified",
    ("pending", "blocked"): "something upstream failed for good",
    ("queued", "running"): "a worker started it",
    ("queued", "done"): "finished",
    ("queued", "failed"): "failed",
    ("queued", "lost"): "its worker died",
    ("queued", "pending"): "given back before it ran",
    ("running", "done"): "finished",
    ("running", "failed"): "failed",
    ("running", "lost"): "its worker died",
    ("running", "pending"): "the run ended without a verdict",
    ("lost", "pending"): "requeued",
    ("lost", "failed"): "lost too often",
    ("lost", "done"): "its result arrived after all",
    ("failed", "pending"): "tried again",
    ("failed", "done"): "a verified result arrived after the verdict (adopted)",
    ("blocked", "pending"): "a new run",
    ("done", "invalid"): "a journaled output no longer verifies",
    ("invalid", "pending"): "to be done again",
}


class IllegalTransition(FarmError):
    """A task was asked to move between two states the transition table does not connect."""

    retryable = False

    def __init__(self, task: str, start: str, finish: str, event: str = ""):
        cause = f" on {event!r}" if event else ""
        super().__init__(f"{task}: illegal transition {start} → {finish}{cause}")
        self.task, self.start, self.finish, self.event = task, start, finish, event

    def __reduce__(self):
        return (type(self), (self.task, self.start, self.finish, self.event))


def check_transition(task: str, start: TaskStatus, finish: TaskStatus, event: str = "") -> None:
    """Raise ``IllegalTransition`` unless ``start → finish`` is in ``TRANSITIONS``."""
    if (start, finish) not in TRANSITIONS:
        raise IllegalTransition(task, start, finish, event)


# -- what the fold gives --------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TaskInfo:
    """One task after the fold: its state, attempts (of its latest run of tries), last completion and last error."""

    id: str
    state: TaskStatus = "pending"
    attempts: int = 0
    worker: str | None = None
    last_done: Done | Adopted | None = None  # the last completion (kept when the task is later redone)
    error: str | None = None
    log: str | None = None
    failed_at: float | None = None
    blocked_by: str | None = None
    executions: int = 0  # completions ever, adopted ones included
    failures: int = 0  # failed attempts ever


@dataclass(frozen=True, slots=True)
class Run:
    """One run of the driver: its ``RunStarted`` and, once it ended, its ``RunEnded``."""

    index: int
    started: RunStarted
    ended: RunEnded | None = None


@dataclass(frozen=True, slots=True)
class Execution:
    """One completion of a task (``Done`` or ``Adopted``) in run ``run`` (-1: before any run event)."""

    task: str
    worker: str | None
    start: float | None
    end: float | None
    run: int
    attempt: int
    adopted: bool = False


@dataclass(frozen=True, slots=True)
class FailedAttempt:
    """One ``Failed`` event (``final``: no retry followed in its run)."""

    task: str
    worker: str | None
    time: float
    run: int
    attempt: int
    error: str
    final: bool
    retryable: bool
    log: str | None = None


@dataclass(frozen=True, slots=True)
class StoryLine:
    """One step of a task's story: an event and the transition it made (None: it changed no state)."""

    time: float
    event: str
    transition: tuple[TaskStatus, TaskStatus] | None
    run: int
    attempt: int | None = None
    worker: str | None = None
    detail: str = ""


@dataclass(frozen=True)
class JobState:
    """A job as its journal tells it; see ``fold``.

    ``stale`` are journaled ids the graph does not hold (an older spec);
    ``anomalies`` the moves the table forbids that the journal records anyway
    (an older farm that re-ran finished work, for instance), counted in
    ``anomaly_count``, the first ones described.
    """

    tasks: dict[str, TaskInfo]
    runs: tuple[Run, ...] = ()
    executions: tuple[Execution, ...] = ()
    failures: tuple[FailedAttempt, ...] = ()
    lost: tuple[tuple[int, Lost], ...] = ()
    stale: frozenset[str] = frozenset()
    anomalies: tuple[str, ...] = ()
    anomaly_count: int = 0
    last_time: float | None = None
    events: tuple[Event, ...] | None = field(default=(), repr=False, compare=False)
    graph_ids: frozenset[str] | None = field(default=None, repr=False, compare=False)

    @property
    def name(self) -> str:
        return self.runs[-1].started.graph if self.runs else ""

    def counts(self) -> dict[str, int]:
        out = {s: 0 for s in STATUSES}
        for t in self.tasks.values():
            out[t.state] += 1
        return out

    def done(self) -> set[str]:
        return {tid for tid, t in self.tasks.items() if t.state == "done"}

    def story(self, task: str) -> tuple[StoryLine, ...]:
        """Every event of ``task`` with the transition it made, in order, run boundaries included."""
        if task not in self.tasks and task not in self.stale:
            raise KeyError(task)
        if self.events is None:
            raise ValueError("this state was folded with keep_events=False: it has no stories")
        mine = (e for e in self.events if not isinstance(e, TaskEvent) or e.task == task)
        folder = _Folder({task} if self.graph_ids is not None else None, strict=False, story_of=task)
        for e in mine:
            folder.apply(e)
        return tuple(folder.story)


def fold(events: Iterable[Event], graph: "TaskGraph | None" = None, *, strict: bool = False,
         keep_events: bool = True) -> JobState:
    """The state of a job from its journal's events (and, when known, its planned graph).

    With ``graph``, its tasks start pending and events of other ids are
    ``stale``; without, the tasks are those the journal names. ``strict``
    raises ``IllegalTransition`` at the first move the table forbids;
    otherwise the move is made and recorded in ``anomalies``. The events are
    kept for ``JobState.story``; a driver resuming a big job passes
    ``keep_events=False`` and keeps only the states (then ``story`` raises).
    """
    ids = frozenset(t.id for t in graph) if graph is not None else None
    folder = _Folder(ids, strict=strict)
    kept: list[Event] | None = [] if keep_events else None
    for e in events:
        if kept is not None:
            kept.append(e)
        folder.apply(e)
    return folder.result(tuple(kept) if kept is not None else None, ids)


# -- the fold ---------------------------------------------------------------------------------------
@dataclass(slots=True)
class _Task:  # the mutable record while folding
    id: str
    state: TaskStatus = "pending"
    attempts: int = 0
    worker: str | None = None
    last_done: Done | Adopted | None = None
    done_run: int = -1
    error: str | None = None
    log: str | None = None
    failed_at: float | None = None
    blocked_by: str | None = None
    executions: int = 0
    failures: int = 0


_MAX_ANOMALIES = 50
# States a new run (or the end of one) sends back to pending.
_RESET_ON_RUN = {"running", "queued", "failed", "blocked", "lost", "invalid"}
_RESET_ON_END = {"running", "queued", "lost"}


class _Folder:
    def __init__(self, ids: frozenset[str] | set[str] | None, strict: bool, story_of: str | None = None):
        self.graph_ids = ids
        self.tasks: dict[str, _Task] = {tid: _Task(tid) for tid in ids} if ids is not None else {}
        self.strict = strict
        self.story_of = story_of
        self.story: list[StoryLine] = []
        self.runs: list[list] = []  # [RunStarted, RunEnded | None]
        self.executions: list[Execution] = []
        self.failures: list[FailedAttempt] = []
        self.lost: list[tuple[int, Lost]] = []
        self.stale: set[str] = set()
        self.anomalies: list[str] = []
        self.anomaly_count = 0
        self.unsettled: set[str] = set()  # ids not pending and not done: what a run boundary may reset
        self.last_time: float | None = None

    @property
    def run(self) -> int:
        return len(self.runs) - 1

    def result(self, events: tuple[Event, ...] | None, ids) -> JobState:
        tasks = {tid: TaskInfo(t.id, t.state, t.attempts, t.worker, t.last_done, t.error, t.log, t.failed_at,
                               t.blocked_by, t.executions, t.failures) for tid, t in self.tasks.items()}
        return JobState(tasks, tuple(Run(i, s, e) for i, (s, e) in enumerate(self.runs)), tuple(self.executions),
                        tuple(self.failures), tuple(self.lost), frozenset(self.stale), tuple(self.anomalies),
                        self.anomaly_count, self.last_time, events, ids)

    # -- moves ------------------------------------------------------------------------------------
    def move(self, t: _Task, new: TaskStatus, e: Event, detail: str = "") -> None:
        old = t.state
        if (old, new) not in TRANSITIONS:
            if self.strict:
                raise IllegalTransition(t.id, old, new, e.name)
            self.anomaly_count += 1
            if len(self.anomalies) < _MAX_ANOMALIES:
                self.anomalies.append(f"{t.id}: {old} → {new} on {e.name!r} (run {self.run + 1})")
            detail = f"{detail}; not an allowed transition" if detail else "not an allowed transition"
        t.state = new
        if new in ("pending", "done"):
            self.unsettled.discard(t.id)
        else:
            self.unsettled.add(t.id)
        if self.story_of == t.id:
            self._tell(e, (old, new), detail)

    def _tell(self, e: Event, transition, detail: str = "") -> None:
        self.story.append(StoryLine(e.time, e.name, transition, self.run, getattr(e, "attempt", None),
                                    getattr(e, "worker", None), detail))

    def task(self, e: TaskEvent) -> _Task | None:
        t = self.tasks.get(e.task)
        if t is None:
            if self.graph_ids is not None:  # an id of an older graph (the spec changed since)
                self.stale.add(e.task)
                return None
            t = self.tasks[e.task] = _Task(e.task)
        return t

    # -- events -----------------------------------------------------------------------------------
    def apply(self, e: Event) -> None:
        if self.last_time is None or e.time > self.last_time:
            self.last_time = e.time
        if isinstance(e, RunStarted):
            self.runs.append([e, None])
            self._boundary(e, _RESET_ON_RUN, f"run {self.run + 1} of {e.graph or 'the job'} started")
        elif isinstance(e, RunEnded):
            if self.runs and self.runs[-1][1] is None:
                self.runs[-1][1] = e
            self._boundary(e, _RESET_ON_END, "interrupted" if e.interrupted else "the run ended")
        elif isinstance(e, TaskEvent):
            t = self.task(e)
            if t is not None:
                _HANDLERS[type(e)](self, t, e)

    def _boundary(self, e: Event, states: set[str], detail: str) -> None:
        moving = [tid for tid in self.unsettled if self.tasks[tid].state in states]
        if self.story_of is not None and self.story_of not in moving:
            self._tell(e, None, detail)
        for tid in moving:
            self.move(self.tasks[tid], "pending", e, detail)

    def submitted(self, t: _Task, e: Submitted) -> None:
        if t.state == "done" and t.done_run < self.run:
            self.move(t, "invalid", e, "this run did not accept its earlier result (its inputs changed)")
        if t.state in ("lost", "invalid", "failed"):
            self.move(t, "pending", e, "requeued")
        t.attempts = e.attempt if e.attempt > 0 else t.attempts + 1
        self.move(t, "running", e)

    def done(self, t: _Task, e: Done | Adopted) -> None:
        adopted = isinstance(e, Adopted)
        if adopted and t.state == "done" and t.last_done is not None and t.last_done.outputs == e.outputs:
            if self.story_of == t.id:
                self._tell(e, None, "already journaled")
            return
        self.move(t, "done", e, ("adopted: " if adopted else "") + f"{len(e.outputs)} output(s)")
        t.last_done, t.done_run, t.worker = e, self.run, e.worker
        t.error = t.log = t.failed_at = None
        t.attempts = max(t.attempts, e.attempt)
        t.executions += 1
        self.executions.append(Execution(t.id, e.worker, e.start, e.end, self.run, e.attempt, adopted))

    def failed(self, t: _Task, e: Failed) -> None:
        self.move(t, "failed", e, e.error.strip().splitlines()[0] if e.error.strip() else e.error)
        t.error, t.log, t.failed_at, t.worker = e.error, e.log, e.time, e.worker or t.worker
        t.failures += 1
        self.failures.append(FailedAttempt(t.id, e.worker, e.time, self.run, e.attempt or t.attempts, e.error,
                                           e.final, e.retryable, e.log))
        if not e.final:
            self.move(t, "pending", e, "to be tried again")

    def lost_(self, t: _Task, e: Lost) -> None:
        self.move(t, "lost", e, e.reason)
        self.lost.append((self.run, e))

    def blocked(self, t: _Task, e: Blocked) -> None:
        self.move(t, "blocked", e, f"by {e.by}")
        t.blocked_by, t.error = e.by, f"blocked by {e.by}"

    def invalid(self, t: _Task, e: Invalid) -> None:
        self.move(t, "invalid", e, e.reason)
        t.error = e.reason


_HANDLERS = {Submitted: _Folder.submitted, Done: _Folder.done, Adopted: _Folder.done, Failed: _Folder.failed,
             Lost: _Folder.lost_, Blocked: _Folder.blocked, Invalid: _Folder.invalid}
