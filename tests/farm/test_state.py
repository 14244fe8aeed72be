"""The fold (the one reader of journals) against recorded journals, the transition table, and stories."""
from __future__ import annotations

import os
import pickle

import pytest

from farm.events import NO_ERROR_TEXT, Done, Failed, RunEnded, RunStarted, Submitted
from farm.journal import Journal
from farm.state import STATUSES, TRANSITIONS, IllegalTransition, check_transition, fold
from jobs.graph import Task, TaskGraph

DATA = os.path.join(os.path.dirname(__file__), "data")


def recorded(name: str) -> list:
    j = Journal(os.path.join(DATA, ".farm"))  # a state dir path; the file is set below
    j.path = os.path.join(DATA, name)
    return list(j.events())


def tiny_graph() -> TaskGraph:
    """The graph the recorded journals were written for (without parameters, as read_graph gives it)."""
    terrain = Task("terrain", "terrain", None, {}, outputs=("terrain/tiny.ter",), intermediate=True)
    renders = tuple(Task(f"render.000{f}.main", "render", f, {}, inputs=("terrain/tiny.ter",),
                         outputs=(f"tiny.000{f}.txt",), deps=("terrain",)) for f in (1, 2, 3))
    assemble = Task("assemble.0002", "assemble", 2, {}, outputs=("tiny.0002.pano.txt",), deps=("render.0002.main",))
    return TaskGraph((terrain,) + renders + (assemble,), name="tiny")


def test_the_table_names_only_known_states():
    assert set(STATUSES) == {"pending", "queued", "running", "done", "failed", "lost", "blocked", "invalid"}
    assert {s for pair in TRANSITIONS for s in pair} == set(STATUSES)
    assert ("done", "running") not in TRANSITIONS and ("done", "pending") not in TRANSITIONS
    assert ("blocked", "running") not in TRANSITIONS
    check_transition("t", "running", "lost")
    with pytest.raises(IllegalTransition, match="t: illegal transition done → running on 'submit'") as info:
        check_transition("t", "done", "running", "submit")
    again = pickle.loads(pickle.dumps(info.value))
    assert (again.task, again.start, again.finish, again.event) == ("t", "done", "running", "submit")


def test_fold_of_a_recorded_journal_of_every_event_type():
    # Worked out by hand from tests/farm/data/journal_v2.jsonl (two runs; see the comments on each task).
    st = fold(recorded("journal_v2.jsonl"), tiny_graph(), strict=True)
    t = st.tasks
    assert {k: v for k, v in st.counts().items() if v} == {"done": 3, "failed": 1, "blocked": 1}
    # terrain: done in run 1 on A.
    assert (t["terrain"].state, t["terrain"].attempts, t["terrain"].executions) == ("done", 1, 1)
    assert t["terrain"].last_done.fingerprint == "f0000000000000aa" and t["terrain"].last_done.meta == {"steps": ["fbm"]}
    # render 1: done in run 1, its output went missing (invalid), done again in run 2 on B.
    r1 = t["render.0001.main"]
    assert (r1.state, r1.attempts, r1.executions, r1.worker, r1.error) == ("done", 1, 2, "tcp://10.0.0.2:4000", None)
    # render 2: failed (retried), still running when run 1 was interrupted, failed for good in run 2.
    r2 = t["render.0002.main"]
    assert (r2.state, r2.attempts, r2.failures, r2.executions) == ("failed", 3, 2, 0)
    assert r2.error == "TaskInputError: /gone/t.ter: cannot read terrain" and r2.failed_at == 2001.5
    # render 3: lost with worker B, resubmitted, the run was interrupted; its commit was adopted before run 2.
    r3 = t["render.0003.main"]
    assert (r3.state, r3.attempts, r3.executions, r3.worker) == ("done", 2, 1, "tcp://10.0.0.2:4000")
    assert (t["assemble.0002"].state, t["assemble.0002"].blocked_by) == ("blocked", "render.0002.main")
    assert [(r.index, r.started.pid, r.ended.interrupted) for r in st.runs] == [(0, 4242, True), (1, 4343, False)]
    assert st.name == "tiny" and st.last_time == 2002.0 and st.anomaly_count == 0 and not st.stale
    assert [(x.task, x.run, x.adopted) for x in st.executions] == [
        ("terrain", 0, False), ("render.0001.main", 0, False), ("render.0003.main", 0, True),
        ("render.0001.main", 1, False)]
    assert [(f.task, f.run, f.final, f.retryable) for f in st.failures] == [
        ("render.0002.main", 0, False, True), ("render.0002.main", 1, True, False)]
    assert [(run, e.task) for run, e in st.lost] == [(0, "render.0003.main")]


def test_fold_without_the_graph_names_the_journaled_tasks():
    st = fold(recorded("journal_v2.jsonl"))
    assert set(st.tasks) == {"terrain", "render.0001.main", "render.0002.main", "render.0003.main", "assemble.0002"}
    assert st.counts()["done"] == 3 and st.graph_ids is None


def test_fold_of_a_schema_1_journal():
    # The first executor's journal: the fingerprint inside meta, a lost result journaled as error "None".
    st = fold(recorded("journal_v1.jsonl"), strict=True)
    assert {tid: i.state for tid, i in st.tasks.items()} == {
        "terrain": "done", "render.0001.main": "done", "render.0003.main": "done"}
    assert st.tasks["render.0003.main"].attempts == 2 and st.tasks["render.0003.main"].failures == 1
    assert st.failures[0].error == NO_ERROR_TEXT and not st.failures[0].final
    assert st.tasks["terrain"].last_done.fingerprint == "f0000000000000aa"
    assert st.runs[0].started.namespace == "" and st.runs[0].ended is not None


def test_graph_tasks_start_pending_and_other_ids_are_stale():
    graph = TaskGraph((Task("terrain", "terrain", None, {}), Task("render.0009.main", "render", 9, {})))
    st = fold(recorded("journal_v2.jsonl"), graph, strict=True)
    assert st.tasks["terrain"].state == "done" and st.tasks["render.0009.main"].state == "pending"
    assert st.stale == {"render.0001.main", "render.0002.main", "render.0003.main", "assemble.0002"}


def test_an_illegal_transition_raises_when_strict_and_is_recorded_otherwise():
    events = [RunStarted(1.0, "g", "g", 1, 1, 1, "h"), Submitted(2.0, "a", 1),
              Done(3.0, "a", 1, "w", 2.0, 3.0), Done(4.0, "a", 1, "w", 2.0, 4.0)]  # finished twice
    with pytest.raises(IllegalTransition, match="a: illegal transition done → done on 'done'"):
        fold(events, strict=True)
    st = fold(events)
    assert st.anomaly_count == 1 and st.anomalies == ("a: done → done on 'done' (run 1)",)
    assert st.tasks["a"].executions == 2  # the journal says it ran twice: it is counted
    # Submitting a finished task again in the same run is the same bug.
    with pytest.raises(IllegalTransition, match="done → running on 'submit'"):
        fold(events[:3] + [Submitted(5.0, "a", 2)], strict=True)


def test_a_later_run_may_redo_a_finished_task():
    # Its inputs changed (a new fingerprint): resume does not accept it, submits it, it goes through invalid.
    events = [RunStarted(1.0, "g", "g", 1, 1, 1, "h"), Submitted(2.0, "a", 1), Done(3.0, "a", 1, "w", 2.0, 3.0),
              RunEnded(4.0, False, 1, 0), RunStarted(5.0, "g", "g", 1, 1, 2, "h"), Submitted(6.0, "a", 1)]
    st = fold(events, strict=True)
    assert st.tasks["a"].state == "running"
    moves = [line.transition for line in st.story("a") if line.transition]
    assert moves == [("pending", "running"), ("running", "done"), ("done", "invalid"), ("invalid", "pending"),
                     ("pending", "running")]


def test_a_run_boundary_sends_unfinished_work_back_to_pending():
    events = [RunStarted(1.0, "g", "g", 3, 3, 1, "h"), Submitted(2.0, "a", 1), Submitted(2.0, "b", 1),
              Failed(3.0, "b", 1, "boom", final=True)]
    assert {k: v.state for k, v in fold(events).tasks.items()} == {"a": "running", "b": "failed"}
    # The driver was killed (no end): a new run resets both.
    st = fold(events + [RunStarted(9.0, "g", "g", 3, 2, 2, "h")], strict=True)
    assert {k: v.state for k, v in st.tasks.items()} == {"a": "pending", "b": "pending"}
    assert st.tasks["b"].error == "boom"  # the last error is kept for the story and the report


def test_story_of_a_task():
    st = fold(recorded("journal_v2.jsonl"), tiny_graph(), strict=True)
    story = st.story("render.0002.main")
    assert [(s.time, s.event, s.transition, s.run, s.attempt) for s in story] == [
        (1000.0, "run", None, 0, None),
        (1003.1, "submit", ("pending", "running"), 0, 1),
        (1004.5, "failed", ("running", "failed"), 0, 1),
        (1004.5, "failed", ("failed", "pending"), 0, 1),
        (1004.6, "submit", ("pending", "running"), 0, 2),
        (1006.0, "end", ("running", "pending"), 0, None),
        (2000.0, "run", None, 1, None),
        (2000.1, "submit", ("pending", "running"), 1, 3),
        (2001.5, "failed", ("running", "failed"), 1, 3),
        (2002.0, "end", None, 1, None),
    ]
    assert story[2].worker == "tcp://10.0.0.1:4000" and story[2].detail == "RenderError: boom"
    lost = st.story("render.0003.main")
    assert [(s.event, s.transition) for s in lost if s.transition] == [
        ("submit", ("pending", "running")), ("lost", ("running", "lost")), ("submit", ("lost", "pending")),
        ("submit", ("pending", "running")), ("end", ("running", "pending")), ("adopted", ("pending", "done"))]
    assert lost[2].detail == "the worker holding it died" and lost[2].worker == "tcp://10.0.0.2:4000"
    with pytest.raises(KeyError):
        st.story("render.0042.main")
    lean = fold(recorded("journal_v2.jsonl"), tiny_graph(), keep_events=False)
    assert lean.tasks == st.tasks and lean.events is None
    with pytest.raises(ValueError, match="keep_events=False"):
        lean.story("render.0003.main")


def test_transitional_replay_is_a_view_of_the_fold(tmp_path):
    os.makedirs(tmp_path / ".farm")
    with open(os.path.join(DATA, "journal_v1.jsonl")) as src, open(tmp_path / ".farm" / "journal.jsonl", "w") as dst:
        dst.write(src.read())
    records = Journal(str(tmp_path / ".farm")).replay()
    r = records["render.0003.main"]
    assert (r.state, r.attempts, r.runs, r.meta) == ("done", 2, 1, {"fingerprint": "f0000000000000b3"})
    assert [o.path for o in r.outputs] == ["tiny.0003.txt"] and r.error is None
