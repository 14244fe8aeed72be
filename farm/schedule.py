"""Which task to run next: a state machine with no I/O, tested without a cluster.

The driver feeds it events (submitted, finished, failed) and asks it for the
tasks that are ready. A task is ready when every dependency is done. A failed
task is tried again up to ``retries`` times when its error is retryable; when
it fails for good, everything downstream of it is blocked, and the rest of the
job goes on.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from jobs.graph import Task, TaskGraph

__all__ = ["Schedule", "Outcome"]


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

    def __post_init__(self) -> None:
        self.tasks = self.graph.by_id()
        self._dependents = self.graph.dependents()
        self.running: set[str] = set()
        self.failed: set[str] = set()
        self.blocked: set[str] = set()
        self.attempts: dict[str, int] = {}
        self._waiting = {t.id: sum(d not in self.done for d in t.deps) for t in self.graph if t.id not in self.done}
        if not self.order:
            self.order = {t.id: i for i, t in enumerate(self.graph)}
        self._ready = {tid for tid, n in self._waiting.items() if n == 0}

    # -- queries ------------------------------------------------------------------------------
    @property
    def todo(self) -> int:
        return len(self._waiting) - len(self.failed) - len(self.blocked)

    def is_finished(self) -> bool:
        return not self._ready and not self.running

    def pop_ready(self) -> list[Task]:
        """The ready tasks, highest priority first, then in preview/planned order; marks them running."""
        ready = sorted(self._ready, key=lambda tid: (-self.tasks[tid].priority, self.order[tid]))
        self._ready.clear()
        for tid in ready:
            self.running.add(tid)
            self.attempts[tid] = self.attempts.get(tid, 0) + 1
        return [self.tasks[tid] for tid in ready]

    # -- events -------------------------------------------------------------------------------
    def finished(self, tid: str) -> list[str]:
        """Record success; returns the ids that became ready."""
        self.running.discard(tid)
        self.done.add(tid)
        self._waiting.pop(tid, None)
        newly = []
        for child in self._dependents[tid]:
            if child in self._waiting and child not in self.blocked:
                self._waiting[child] -= 1
                if self._waiting[child] == 0:
                    self._ready.add(child)
                    newly.append(child)
        return newly

    def failed_attempt(self, tid: str, retryable: bool = True) -> Outcome:
        self.running.discard(tid)
        if retryable and self.attempts.get(tid, 0) <= self.retries:
            self._ready.add(tid)
            return Outcome("retry")
        self.failed.add(tid)
        blocked = []
        stack = list(self._dependents[tid])
        while stack:
            child = stack.pop()
            if child in self._waiting and child not in self.blocked:
                self.blocked.add(child)
                self._ready.discard(child)
                blocked.append(child)
                stack.extend(self._dependents[child])
        return Outcome("failed", tuple(sorted(blocked)))

    def requeue(self, tid: str) -> None:
        """A running task was lost without a verdict (its worker vanished): run it again, same attempt count."""
        if tid in self.running:
            self.running.discard(tid)
            self._ready.add(tid)
