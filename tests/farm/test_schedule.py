"""The scheduling state machine, without a cluster."""
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from farm.schedule import BAD_WORKER_FAILURES, Schedule
from farm.state import STATUSES, IllegalTransition
from jobs.graph import Task, TaskGraph


def graph():
    tasks = [Task("terrain", "terrain", None, {})]
    for f in range(3):
        faces = [Task(f"render.{f}.{c}", "render", f, {}, deps=("terrain",)) for c in "fr"]
        tasks += faces + [Task(f"assemble.{f}", "assemble", f, {}, deps=tuple(t.id for t in faces), priority=1)]
    return TaskGraph(tuple(tasks))


def ids(tasks):
    return [t.id for t in tasks]


def test_dependencies_release_in_order():
    s = Schedule(graph())
    assert ids(s.pop_ready()) == ["terrain"]
    assert s.pop_ready() == []
    s.finished("terrain")
    assert len(s.pop_ready()) == 6
    s.finished("render.0.f")
    assert s.pop_ready() == []
    s.finished("render.0.r")
    assert ids(s.pop_ready()) == ["assemble.0"]  # one frame's assembly does not wait for other frames


def test_retry_then_fail_blocks_only_downstream():
    s = Schedule(graph(), retries=1)
    s.pop_ready(); s.finished("terrain")
    s.pop_ready()
    assert s.failed_attempt("render.1.f").action == "retry"
    assert ids(s.pop_ready()) == ["render.1.f"]
    outcome = s.failed_attempt("render.1.f")
    assert outcome.action == "failed" and outcome.blocked == ("assemble.1",)
    for t in ("render.0.f", "render.0.r", "render.1.r", "render.2.f", "render.2.r"):
        s.finished(t)
    assert sorted(ids(s.pop_ready())) == ["assemble.0", "assemble.2"]
    s.finished("assemble.0"); s.finished("assemble.2")
    assert s.is_finished() and s.failed == {"render.1.f"} and s.blocked == {"assemble.1"}


def test_non_retryable_fails_at_once():
    s = Schedule(graph(), retries=5)
    s.pop_ready()
    assert s.failed_attempt("terrain", retryable=False).action == "failed"
    assert len(s.blocked) == 9 and s.is_finished()


def test_resume_starts_after_done_tasks_and_priority_first():
    g = graph()
    done = {"terrain", "render.0.f", "render.0.r", "render.1.f"}
    s = Schedule(g, done=set(done))
    assert ids(s.pop_ready()) == ["assemble.0", "render.1.r", "render.2.f", "render.2.r"]


# -- the transition table, the heap, lost tasks, bad workers, timeouts ------------------------------

def test_illegal_moves_raise():
    s = Schedule(graph())
    [terrain] = s.pop_ready()
    s.finished("terrain")
    with pytest.raises(IllegalTransition, match="terrain: illegal transition done → done"):
        s.finished("terrain")  # a finished task is never finished (or run) again
    with pytest.raises(IllegalTransition, match="done → failed"):
        s.failed_attempt("terrain")
    with pytest.raises(IllegalTransition, match="done → lost"):
        s.lost("terrain")
    with pytest.raises(IllegalTransition, match="pending → failed"):
        s.failed_attempt("render.0.f")  # never handed out
    with pytest.raises(IllegalTransition, match="nope: illegal transition unknown → done"):
        s.finished("nope")
    assert s.state["terrain"] == "done" and s.state["render.0.f"] == "pending"


def test_pop_ready_with_a_limit_keeps_priority_then_order():
    tasks = [Task(f"t{i}", "render", i, {}, priority=i % 3) for i in range(30)]
    order = {f"t{i}": 30 - i for i in range(30)}  # a preview order: the last task first
    s = Schedule(TaskGraph(tuple(tasks)), order=order)
    first = ids(s.pop_ready(limit=4))
    assert first == ["t29", "t26", "t23", "t20"]  # priority 2, latest first
    rest = ids(s.pop_ready(limit=100))
    assert len(rest) == 26 and rest[:6] == ["t17", "t14", "t11", "t8", "t5", "t2"]
    assert [int(t[1:]) % 3 for t in rest] == sorted((int(t[1:]) % 3 for t in rest), reverse=True)
    assert s.pop_ready(limit=5) == [] and s.counts()["queued"] == 30


def test_pop_ready_is_fast_for_120000_tasks():
    tasks = [Task(f"render.{i}.{c}", "render", i, {}, priority=c == "f") for i in range(20000) for c in "frblud"]
    s = Schedule(TaskGraph(tuple(tasks)))
    t0 = time.perf_counter()
    batches = [s.pop_ready(limit=16) for _ in range(100)]
    for b in batches:
        for t in b:
            s.finished(t.id)
    seconds = time.perf_counter() - t0
    assert sum(map(len, batches)) == 1600 and seconds < 0.5, seconds
    assert all(t.id.endswith(".f") for t in batches[0])


def test_a_lost_task_counts_an_attempt_then_fails_and_blocks():
    s = Schedule(graph(), retries=1)
    s.pop_ready(); s.finished("terrain")
    s.pop_ready()
    assert s.lost("render.2.r").action == "retry"
    assert s.state["render.2.r"] == "pending" and s.attempts["render.2.r"] == 1
    assert ids(s.pop_ready()) == ["render.2.r"] and s.attempts["render.2.r"] == 2
    outcome = s.lost("render.2.r")
    assert outcome.action == "failed" and outcome.blocked == ("assemble.2",)
    assert s.state["render.2.r"] == "failed" and s.state["assemble.2"] == "blocked"


def test_requeue_counts_no_attempt():
    s = Schedule(graph())
    s.pop_ready()
    s.requeue("terrain")
    assert s.state["terrain"] == "pending" and s.attempts["terrain"] == 0
    s.pop_ready()
    assert s.attempts["terrain"] == 1


def test_a_worker_failing_three_tasks_is_avoided():
    s = Schedule(graph(), retries=5)
    s.pop_ready(); s.finished("terrain")
    s.pop_ready()
    bad, good = "tcp://10.0.0.9:1", "tcp://10.0.0.1:1"
    assert not s.worker_failed(bad, "render.0.f", retryable=False)  # bad input says nothing about the worker
    assert not s.worker_failed(bad, "render.0.f") and not s.worker_failed(bad, "render.0.f")  # one task, twice
    assert not s.worker_failed(bad, "render.1.f")
    assert not s.worker_failed(good, "render.1.r")
    assert s.avoided_workers == frozenset()
    assert s.worker_failed(bad, "render.2.f") is True and s.avoided_workers == {bad}
    assert not s.worker_failed(bad, "render.2.r")  # already avoided: said once
    assert BAD_WORKER_FAILURES == 3 and not s.worker_failed(None, "render.2.r")


def test_overdue_tasks():
    s = Schedule(graph(), timeout=10.0)
    s.pop_ready(); s.finished("terrain")
    s.pop_ready()
    s.started("render.0.f", 100.0)
    s.started("render.1.f", 95.0)
    s.started("render.1.f", 99.0)  # told twice: the first start counts
    assert s.overdue(104.0) == [] and s.overdue(105.5) == ["render.1.f"]
    assert s.overdue(111.0) == ["render.1.f", "render.0.f"]
    s.finished("render.1.f")
    assert s.overdue(111.0) == ["render.0.f"]
    assert s.failed_attempt("render.0.f").action == "retry" and s.overdue(1e9) == []
    assert Schedule(graph()).overdue(1e9) == []  # no timeout: nothing is ever overdue


# -- a property: random event sequences never break the invariants ----------------------------------
@st.composite
def graphs(draw):
    n = draw(st.integers(1, 12))
    tasks = []
    for i in range(n):
        deps = draw(st.sets(st.integers(0, i - 1), max_size=3)) if i else set()
        tasks.append(Task(f"t{i}", "k", None, {}, deps=tuple(f"t{d}" for d in sorted(deps)),
                          priority=draw(st.integers(0, 2))))
    return TaskGraph(tuple(tasks))


ACTIONS = ("pop", "start", "finish", "fail", "fail_final", "lost", "requeue", "illegal")


def _upstream_failed(s: Schedule, tid: str) -> bool:
    stack, seen = list(s.tasks[tid].deps), set()
    while stack:
        d = stack.pop()
        if d in s.failed:
            return True
        if d not in seen:
            seen.add(d)
            stack.extend(s.tasks[d].deps)
    return False


def _check_invariants(s: Schedule, ever_done: set[str]) -> None:
    assert set(s.state) == set(s.tasks)  # each task has exactly one state, one of the Literal's
    assert set(s.state.values()) <= set(STATUSES)
    by_state = {st_: {t for t, v in s.state.items() if v == st_} for st_ in STATUSES}
    assert s.running == by_state["queued"] | by_state["running"]
    assert s.done == by_state["done"] and s.failed == by_state["failed"] and s.blocked == by_state["blocked"]
    assert not by_state["lost"] and not by_state["invalid"]  # transient inside one call
    assert ever_done <= s.done  # done stays done
    for tid in s.blocked:  # blocked only downstream of a task that failed for good
        assert _upstream_failed(s, tid)
    for tid in s.running | s.done:  # nothing ran before its dependencies were done (resume-done aside)
        assert all(d in s.done for d in s.tasks[tid].deps)


@settings(max_examples=150, deadline=None)
@given(g=graphs(), data=st.data(), retries=st.integers(0, 2))
def test_random_event_sequences_keep_the_invariants(g, data, retries):
    s = Schedule(g, retries=retries, timeout=5.0)
    ever_done: set[str] = set()
    for step in range(60):
        if s.is_finished():
            break
        action = data.draw(st.sampled_from(ACTIONS))
        running = sorted(s.running)
        if action == "pop":
            batch = s.pop_ready(limit=data.draw(st.integers(1, 4)))
            assert not {t.id for t in batch} & ever_done  # a done task is never handed out again
        elif action == "illegal" and ever_done:
            tid = data.draw(st.sampled_from(sorted(ever_done)))
            with pytest.raises(IllegalTransition):
                data.draw(st.sampled_from([s.finished, s.failed_attempt, s.lost, s.requeue]))(tid)
        elif running and action != "illegal":
            tid = data.draw(st.sampled_from(running))
            if action == "start":
                s.started(tid, float(step))
            elif action == "finish":
                s.finished(tid)
                ever_done.add(tid)
            elif action in ("fail", "fail_final"):
                before = s.attempts[tid]
                outcome = s.failed_attempt(tid, retryable=action == "fail")
                assert outcome.action == ("retry" if action == "fail" and before <= retries else "failed")
            elif action == "lost":
                s.lost(tid)
            else:
                s.requeue(tid)
        _check_invariants(s, ever_done)
    assert all(s.attempts.get(t, 0) <= retries + 1 for t in s.tasks)
