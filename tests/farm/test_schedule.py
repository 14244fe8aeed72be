"""The scheduling state machine, without a cluster."""
from farm.schedule import Schedule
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
