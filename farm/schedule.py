"""Which task to run next: a state machine with no I/O, tested without a cluster.

The driver feeds it what happens (handed out, started, finished, failed, lost
with a worker) and asks it for the tasks that are ready. A task is ready when
every dependency is done. Each task's state is one ``farm.state.TaskStatus``
and moves only along ``farm.state.TRANSITIONS``: an illegal move raises
``IllegalTransition`` (a driver bug, caught in tests, never a silent re-run).

A failed or lost task is tried again while it has attempts left (``retries``
beyond the first) and its error is retryable; when it fails for good,
everything downstream of it is blocked and the rest of the job goes on. A
worker on which ``bad_worker_failures`` different tasks failed retryably is
avoided, and a task tried again goes to a worker it has not failed on when
there is one (``retry_elsewhere``). With a ``timeout``, ``overdue(now)`` names the tasks running longer.

Example
-------
>>> s = Schedule(graph)                             # doctest: +SKIP
>>> batch = s.pop_ready(limit=8)                    # doctest: +SKIP
>>> s.finished(batch[0].id)                         # doctest: +SKIP
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

from jobs.graph import Task, TaskGraph

from .state import STATUSES, IllegalTransition, TaskStatus, check_transition

__all__ = ["Schedule", "Outcome", "BAD_WORKER_FAILURES"]

#: A worker on which this many different tasks failed (retryably) gets no more tasks of this job.
BAD_WORKER_FAILURES = 3


@dataclass(frozen=True)
class Outcome:
    """What became of a failure: ``retry`` (submit again) or ``failed`` (with the blocked ids)."""

    action: str
    blocked: tuple[str, ...] = ()


@dataclass
class Schedule:
    graph: TaskGraph
    done: set[str] = field(default_factory=set)
    retries: int = 2
    order: dict[str, int] = field(default_factory=dict)
    timeout: float | None = None
    bad_worker_failures: int = BAD_WORKER_FAILURES

    def __post_init__(self) -> None:
        self.tasks = self.graph.by_id()
        self._dependents = self.graph.dependents()
        self.done = {tid for tid in self.done if tid in self.tasks}
        self.state: dict[str, TaskStatus] = {tid: ("done" if tid in self.done else "pending") for tid in self.tasks}
        self.running: set[str] = set()  # handed out and without a verdict: queued or running
        self.failed: set[str] = set()
        self.blocked: set[str] = set()
        self.attempts: dict[str, int] = {}
        self._waiting = {t.id: sum(d not in self.done for d in t.deps) for t in self.graph if t.id not in self.done}
        if not self.order:
            self.order = {t.id: i for i, t in enumerate(self.graph)}
        self._ready: set[str] = {tid for tid, n in self._waiting.items() if n == 0}
        # Entries of ids no longer in _ready (blocked) are skipped when they surface.
        self._heap = [self._key(tid) for tid in self._ready]
        heapq.heapify(self._heap)
        self._started: dict[str, float] = {}
        self._worker_failures: dict[str, set[str]] = {}
        self._avoided: set[str] = set()
        self._failed_on: dict[str, set[str]] = {}  # task → workers it failed on (retryably)

    def _key(self, tid: str) -> tuple[int, int, str]:
        return (-self.tasks[tid].priority, self.order[tid], tid)

    def _move(self, tid: str, new: TaskStatus, why: str) -> None:
        if tid not in self.state:
            raise IllegalTransition(tid, "unknown", new, why)  # not a task of this graph
        check_transition(tid, self.state[tid], new, why)
        self.state[tid] = new

    def _make_ready(self, tid: str) -> None:
        self._ready.add(tid)
        heapq.heappush(self._heap, self._key(tid))

    # -- queries ------------------------------------------------------------------------------
    @property
    def todo(self) -> int:
        return len(self._waiting) - len(self.failed) - len(self.blocked)

    def is_finished(self) -> bool:
        return not self._ready and not self.running

    def counts(self) -> dict[str, int]:
        out = {s: 0 for s in STATUSES}
        for s in self.state.values():
            out[s] += 1
        return out

    @property
    def avoided_workers(self) -> frozenset[str]:
        """Workers that failed too many different tasks: give them no more."""
        return frozenset(self._avoided)

    def retry_elsewhere(self, tid: str) -> frozenset[str]:
        """Workers ``tid`` failed on: its next attempt should go to another (if one is there)."""
        return frozenset(self._failed_on.get(tid, ()))

    def overdue(self, now: float) -> list[str]:
        """Tasks started (``started``) more than ``timeout`` seconds before ``now``, longest first."""
        if self.timeout is None:
            return []
        late = [(t0, tid) for tid, t0 in self._started.items() if now - t0 > self.timeout]
        return [tid for _, tid in sorted(late)]

    # -- handing out --------------------------------------------------------------------------
    def pop_ready(self, limit: int | None = None) -> list[Task]:
        """Up to ``limit`` ready tasks (all without one), highest priority first, then in
        preview/planned order; marks them queued and counts an attempt. O(k log n)."""
        out: list[Task] = []
        while self._heap and (limit is None or len(out) < limit):
            tid = heapq.heappop(self._heap)[2]
            if tid not in self._ready:
                continue
            self._ready.discard(tid)
            self._move(tid, "queued", "pop_ready")
            self.running.add(tid)
            self.attempts[tid] = self.attempts.get(tid, 0) + 1
            out.append(self.tasks[tid])
        return out

    def started(self, tid: str, now: float) -> None:
        """A worker began ``tid`` at ``now`` (the clock ``overdue`` is asked with)."""
        if self.state.get(tid) != "running":
            self._move(tid, "running", "started")
            self._started[tid] = now

    # -- verdicts -----------------------------------------------------------------------------
    def finished(self, tid: str) -> list[str]:
        """Record success (or an adopted completion of a task not handed out); returns the ids that became ready."""
        self._move(tid, "done", "finished")
        self._release(tid)
        self._ready.discard(tid)
        self.done.add(tid)
        self._waiting.pop(tid, None)
        newly = []
        for child in self._dependents[tid]:
            if child in self._waiting and self.state[child] == "pending":
                self._waiting[child] -= 1
                if self._waiting[child] == 0:
                    self._make_ready(child)
                    newly.append(child)
        return newly

    def failed_attempt(self, tid: str, retryable: bool = True) -> Outcome:
        """An attempt raised: retry while attempts are left and the error is retryable, else fail for good."""
        self._move(tid, "failed", "failed")
        self._release(tid)
        if retryable and self.attempts.get(tid, 0) <= self.retries:
            self._move(tid, "pending", "retry")
            self._make_ready(tid)
            return Outcome("retry")
        return self._fail(tid)

    def lost(self, tid: str) -> Outcome:
        """The worker holding ``tid`` died: the attempt counts (our policy, not dask's); retry or fail for good."""
        self._move(tid, "lost", "lost")
        self._release(tid)
        if self.attempts.get(tid, 0) <= self.retries:
            self._move(tid, "pending", "requeued")
            self._make_ready(tid)
            return Outcome("retry")
        self._move(tid, "failed", "lost too often")
        return self._fail(tid)

    def requeue(self, tid: str) -> None:
        """A handed-out task came back without having run (cancelled, given back): ready again, no attempt counted."""
        self._move(tid, "pending", "requeue")
        self._release(tid)
        self.attempts[tid] = max(0, self.attempts.get(tid, 0) - 1)
        self._make_ready(tid)

    def worker_failed(self, worker: str | None, tid: str, retryable: bool = True) -> bool:
        """Count a failure of ``tid`` on ``worker``; True when that makes the worker avoided.

        A deterministic error (bad input) says nothing about the worker and is not counted.
        """
        if not worker or not retryable:
            return False
        self._failed_on.setdefault(tid, set()).add(worker)
        tids = self._worker_failures.setdefault(worker, set())
        tids.add(tid)
        if len(tids) >= self.bad_worker_failures and worker not in self._avoided:
            self._avoided.add(worker)
            return True
        return False

    # -- internals ----------------------------------------------------------------------------
    def _release(self, tid: str) -> None:
        self.running.discard(tid)
        self._started.pop(tid, None)

    def _fail(self, tid: str) -> Outcome:
        self.failed.add(tid)
        blocked = []
        stack = list(self._dependents[tid])
        while stack:
            child = stack.pop()
            if child in self._waiting and self.state[child] == "pending":
                self._move(child, "blocked", f"blocked by {tid}")
                self.blocked.add(child)
                self._ready.discard(child)
                blocked.append(child)
                stack.extend(self._dependents[child])
        return Outcome("failed", tuple(sorted(blocked)))
