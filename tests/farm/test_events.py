"""The journal's typed events and the journal file: round trips, schema-1 upgrades, crashes mid-line."""
from __future__ import annotations

import json
import os
import pickle

import pytest

from farm.events import (EVENT_TYPES, NO_ERROR_TEXT, SCHEMA_VERSION, Adopted, Blocked, Done, Event, EventError, Failed,
                         Invalid, Lost, RunEnded, RunStarted, Submitted)
from farm.journal import Journal, JournalError
from farm.layout import state_dir
from farm.verify import FileRecord

DATA = os.path.join(os.path.dirname(__file__), "data")
OUT = (FileRecord("tiny.0001.exr", 10, "ab" * 32),)

EXAMPLES = [
    RunStarted(1.0, "tiny", "tiny", 5, 4, 4242, "node-1"),
    Submitted(2.0, "render.0001.main", 1),
    Done(3.0, "render.0001.main", 1, "tcp://a:1", 2.1, 2.9, OUT, "f" * 16, {"deleted": 2}),
    Adopted(4.0, "render.0002.main", 2, "tcp://b:1", 3.1, 3.9, OUT, "e" * 16),
    Failed(5.0, "render.0003.main", 1, "RenderError: boom", "tcp://a:1", "/logs/x.log", True, False),
    Lost(6.0, "render.0004.main", 1, "tcp://b:1", "the worker holding it died"),
    Blocked(7.0, "assemble.0003", "render.0003.main"),
    Invalid(8.0, "render.0001.main", "tiny.0001.exr: missing"),
    RunEnded(9.0, True, 2, 1),
]


def test_every_event_round_trips_with_its_version():
    assert {type(e) for e in EXAMPLES} == set(EVENT_TYPES.values())
    for e in EXAMPLES:
        line = e.to_json()
        assert line["v"] == SCHEMA_VERSION == 2 and line["event"] == e.name
        again = Event.from_json(json.loads(json.dumps(line)))
        assert again == e and type(again) is type(e)


def test_schema_1_lines_are_upgraded():
    done = Event.from_json({"event": "done", "time": 3.0, "task": "t", "attempt": 1, "worker": "w", "start": 1,
                            "end": 2, "outputs": [{"path": "a.exr", "size": 3, "sha256": "cd"}],
                            "meta": {"fingerprint": "ff00", "deleted": 1}})
    assert isinstance(done, Done) and done.fingerprint == "ff00" and done.meta == {"deleted": 1}
    assert done.outputs == (FileRecord("a.exr", 3, "cd"),) and done.start == 1.0
    run = Event.from_json({"event": "run", "time": 1.0, "graph": "g", "tasks": 3, "todo": 3, "pid": 9})
    assert run == RunStarted(1.0, "g", "", 3, 3, 9, None)  # the legacy namespace; no host before it was written
    # The first executor journaled lost results as failures whose error was the text "None".
    failed = Event.from_json({"event": "failed", "time": 2.0, "task": "t", "attempt": 2, "error": "None",
                              "worker": None, "log": None, "final": False})
    assert failed.error == NO_ERROR_TEXT and failed.retryable and not failed.final
    assert Event.from_json({"event": "submit", "time": 1.0, "task": "t"}).attempt == 0  # unknown: the next one


def test_a_failure_never_says_none():
    for error in (None, "None", "", "  "):
        assert Failed(1.0, "t", 1, error).error == NO_ERROR_TEXT  # type: ignore[arg-type]
    assert Failed(1.0, "t", 1, "ValueError: x").error == "ValueError: x"


@pytest.mark.parametrize("line, where", [
    ({"v": 2, "event": "exploded", "time": 1.0}, "event: unknown event 'exploded'; expected one of adopted, blocked"),
    ({"v": 3, "event": "submit", "time": 1.0, "task": "t", "attempt": 1}, "v: schema version 3"),
    ({"v": 2, "event": "submit", "time": 1.0, "task": "t", "attempt": "x"}, "submit.attempt: bad value 'x'"),
    ({"v": 2, "event": "submit", "time": 1.0, "attempt": 1}, "submit.task: missing"),
    ({"v": 2, "event": "end", "time": 1.0, "interrupted": "yes", "done": 1, "failed": 0}, "end.interrupted: bad value"),
    ([1, 2], "expected a JSON object, got list"),
])
def test_bad_lines_name_the_field(line, where):
    with pytest.raises(EventError) as info:
        Event.from_json(line)
    assert where in str(info.value) and info.value.retryable is False
    again = pickle.loads(pickle.dumps(info.value))
    assert str(again) == str(info.value) and again.field == info.value.field


# -- the journal file -----------------------------------------------------------------------------
def test_journal_appends_and_reads_typed_events(tmp_path):
    sd = state_dir(str(tmp_path), "tiny")
    j = Journal(sd)
    for e in EXAMPLES[:3]:
        j.append(e)
    # Flushed at every event: another reader sees them before the writer closes.
    assert list(Journal(sd).events()) == EXAMPLES[:3]
    j.close()
    lines = open(os.path.join(sd, "journal.jsonl")).read().splitlines()
    assert len(lines) == 3 and all(json.loads(line)["v"] == 2 for line in lines)


def test_a_half_line_is_skipped_and_the_next_writer_starts_a_fresh_line(tmp_path):
    sd = str(tmp_path / ".farm" / "tiny")
    with Journal(sd) as j:
        j.append(EXAMPLES[0])
    path = os.path.join(sd, "journal.jsonl")
    with open(path, "a") as fh:
        fh.write('{"v": 2, "event": "done", "task": "ren')  # the driver was killed mid-line
    j = Journal(sd)
    assert list(j.events()) == EXAMPLES[:1] and j.skipped == [2]
    with Journal(sd) as j:  # the resumed driver's first event must not be glued to the fragment
        j.append(EXAMPLES[1])
    j = Journal(sd)
    assert list(j.events()) == EXAMPLES[:2] and j.skipped == [2]
    lines = open(path).read().splitlines()
    assert lines[1] == '{"v": 2, "event": "done", "task": "ren' and json.loads(lines[2])["event"] == "submit"


def test_an_event_glued_to_a_fragment_by_an_older_writer_is_recovered(tmp_path):
    sd = str(tmp_path / ".farm")
    os.makedirs(sd)
    with open(os.path.join(sd, "journal.jsonl"), "w") as fh:
        fh.write('{"event": "done", "task": "ren' + json.dumps({"event": "run", "time": 1.0, "graph": "g", "tasks": 1,
                                                                "todo": 1, "pid": 5}) + "\n")
    assert list(Journal(sd).events()) == [RunStarted(1.0, "g", "", 1, 1, 5, None)]


def test_a_foreign_line_in_the_middle_is_an_error_with_its_line(tmp_path):
    sd = str(tmp_path / ".farm" / "tiny")
    with Journal(sd) as j:
        j.append(EXAMPLES[0])
    with open(os.path.join(sd, "journal.jsonl"), "a") as fh:
        fh.write('{"v": 2, "event": "submit", "time": 1.0, "task": 7, "attempt": 1}\n')
    with pytest.raises(JournalError, match=r"journal.jsonl:2: submit.task: bad value 7"):
        list(Journal(sd).events())


def test_the_recorded_journals_read(tmp_path):
    v2 = Journal(str(tmp_path / ".farm" / "x"))
    v2.path = os.path.join(DATA, "journal_v2.jsonl")
    events = list(v2.events())
    assert {e.name for e in events} == set(EVENT_TYPES) and v2.skipped == [22]
    v1 = Journal(str(tmp_path / ".farm"))
    v1.path = os.path.join(DATA, "journal_v1.jsonl")
    events = list(v1.events())
    assert len(events) == 10 and v1.skipped == [11]
    assert [e.error for e in events if isinstance(e, Failed)] == [NO_ERROR_TEXT]


def test_append_takes_only_typed_events(tmp_path):
    j = Journal(str(tmp_path / ".farm" / "tiny"))
    with pytest.raises(TypeError, match="expected a farm.events event, got str"):
        j.append("done")  # type: ignore[arg-type]
    assert not os.path.exists(j.path)
