"""The journal's vocabulary: one typed, frozen record per thing that happens to a job.

Each event is a small frozen dataclass with ``to_json()`` (a plain dict, the
journal line) and ``Event.from_json(d)`` (dispatch on ``"event"``). Every line
carries ``"v": SCHEMA_VERSION``. Lines without ``"v"`` were written before
events were typed (schema 1: raw dicts with the same names); they are upgraded
on reading, so an output directory from an older farm still resumes.

Example
-------
>>> e = Submitted(time=1.0, task="render.0001.main", attempt=1)
>>> e.to_json()
{'v': 2, 'event': 'submit', 'time': 1.0, 'task': 'render.0001.main', 'attempt': 1}
>>> Event.from_json(e.to_json()) == e
True
"""
from __future__ import annotations

import sys
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Callable, ClassVar

from .errors import FarmError
from .verify import FileRecord

__all__ = ["SCHEMA_VERSION", "Event", "TaskEvent", "RunStarted", "Submitted", "Done", "Adopted", "Failed", "Lost",
           "Blocked", "Invalid", "RunEnded", "EventError", "NO_ERROR_TEXT", "EVENT_TYPES"]

SCHEMA_VERSION = 2

#: What a failure without a message says (schema 1 wrote the text "None" when dask lost a result with its worker).
NO_ERROR_TEXT = "failed without an error message (the worker holding it died or its result was lost)"


class EventError(FarmError):
    """A journal line that is valid JSON but not an event this farm knows (``field`` names the bad part)."""

    retryable = False

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}" if field else message)
        self.field, self.message = field, message

    def __reduce__(self):
        return (type(self), (self.field, self.message))


class Event:
    """Base of every journal event; ``name`` is the ``"event"`` value of its lines."""

    __slots__ = ()
    name: ClassVar[str] = ""
    time: float

    def to_json(self) -> dict:
        out: dict[str, Any] = {"v": SCHEMA_VERSION, "event": self.name}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if f.name == "outputs":
                value = [{"path": o.path, "size": o.size, "sha256": o.sha256} for o in value]
            elif f.name == "meta":
                value = dict(value)
            out[f.name] = value
        return out

    @staticmethod
    def from_json(data: Any) -> "Event":
        """The event a journal line holds; schema-1 lines (no ``"v"``) are upgraded. Raises ``EventError``."""
        if not isinstance(data, dict):
            raise EventError("", f"expected a JSON object, got {type(data).__name__}")
        version = data.get("v", 1)
        if version == 1:
            data = _upgrade_v1(data)
        elif version != SCHEMA_VERSION:
            raise EventError("v", f"schema version {version!r}; this farm reads 1 and {SCHEMA_VERSION} "
                                  "(written by a newer farm?)")
        name = data.get("event")
        cls = EVENT_TYPES.get(name)  # type: ignore[arg-type]
        if cls is None:
            raise EventError("event", f"unknown event {name!r}; expected one of {', '.join(sorted(EVENT_TYPES))}")
        kwargs = {}
        for key, convert, absent in _PLANS[cls]:  # a journal holds hundreds of thousands of lines: kept lean
            value = data.get(key)
            if value is not None:
                try:
                    kwargs[key] = convert(value)
                except (TypeError, ValueError, KeyError, AttributeError) as exc:
                    raise EventError(f"{name}.{key}", f"bad value {value!r} ({exc})") from None
            elif absent is _NONE:
                kwargs[key] = None
            elif absent is _REQUIRED:
                raise EventError(f"{name}.{key}", "missing")
        return cls(**kwargs)

    # Transitional: dict-style reads for callers written against schema-1 raw dicts (tests of the
    # driver read ``e.get("event")``). Goes once every reader uses the typed fields.
    def get(self, key: str, default: Any = None) -> Any:
        if key == "event":
            return self.name
        return getattr(self, key, default)


class TaskEvent(Event):
    """An event about one task (``task`` is its id)."""

    __slots__ = ()
    task: str


@dataclass(frozen=True, slots=True)
class RunStarted(Event):
    """A driver started a run of the job: ``tasks`` in the graph, ``todo`` of them left to run."""

    name: ClassVar[str] = "run"
    time: float
    graph: str
    namespace: str
    tasks: int
    todo: int
    pid: int | None
    host: str | None


@dataclass(frozen=True, slots=True)
class Submitted(TaskEvent):
    """The driver handed the task to the cluster; ``attempt`` counts from 1 (0: unknown, the next one)."""

    name: ClassVar[str] = "submit"
    time: float
    task: str
    attempt: int


@dataclass(frozen=True, slots=True)
class Done(TaskEvent):
    """The task finished and its outputs verified: ``outputs`` with sizes and checksums, ``start``/``end`` on ``worker``."""

    name: ClassVar[str] = "done"
    time: float
    task: str
    attempt: int
    worker: str | None
    start: float | None
    end: float | None
    outputs: tuple[FileRecord, ...] = ()
    fingerprint: str | None = None
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Adopted(TaskEvent):
    """A completion a worker committed that the journal missed (found on resume or drain), verified, taken as done."""

    name: ClassVar[str] = "adopted"
    time: float
    task: str
    attempt: int
    worker: str | None
    start: float | None
    end: float | None
    outputs: tuple[FileRecord, ...] = ()
    fingerprint: str | None = None
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Failed(TaskEvent):
    """An attempt failed with ``error`` (never empty). ``final``: no retry follows; ``retryable``: the error's kind."""

    name: ClassVar[str] = "failed"
    time: float
    task: str
    attempt: int
    error: str
    worker: str | None = None
    log: str | None = None
    retryable: bool = True
    final: bool = True

    def __post_init__(self) -> None:
        if self.error is None or not str(self.error).strip() or str(self.error).strip() == "None":
            object.__setattr__(self, "error", NO_ERROR_TEXT)


@dataclass(frozen=True, slots=True)
class Lost(TaskEvent):
    """The worker holding the task died (or left) before a verdict; the attempt counts, the task is requeued."""

    name: ClassVar[str] = "lost"
    time: float
    task: str
    attempt: int
    worker: str | None
    reason: str = "the worker holding it died"


@dataclass(frozen=True, slots=True)
class Blocked(TaskEvent):
    """The task cannot run in this run: ``by`` (upstream) failed for good."""

    name: ClassVar[str] = "blocked"
    time: float
    task: str
    by: str


@dataclass(frozen=True, slots=True)
class Invalid(TaskEvent):
    """A journaled output of the task no longer verifies (``reason``); it is to be done again."""

    name: ClassVar[str] = "invalid"
    time: float
    task: str
    reason: str


@dataclass(frozen=True, slots=True)
class RunEnded(Event):
    """The run ended (``interrupted``: by a signal), with how many tasks it finished and failed."""

    name: ClassVar[str] = "end"
    time: float
    interrupted: bool
    done: int
    failed: int


EVENT_TYPES: dict[str, type[Event]] = {c.name: c for c in (RunStarted, Submitted, Done, Adopted, Failed, Lost,
                                                            Blocked, Invalid, RunEnded)}


def _str(v: Any) -> str:
    if type(v) is not str:
        raise TypeError("expected text")
    return v


def _int(v: Any) -> int:
    if type(v) is int:
        return v
    if type(v) is not float or int(v) != v:
        raise TypeError("expected an integer")
    return int(v)


def _float(v: Any) -> float:
    if type(v) is float:
        return v
    if type(v) is not int:
        raise TypeError("expected a number")
    return float(v)


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise TypeError("expected true or false")
    return v


def _name(v: Any) -> str:
    # Task ids and worker addresses recur on many lines: one string object each.
    return sys.intern(_str(v))


def _outputs(v: Any) -> tuple[FileRecord, ...]:
    return tuple([FileRecord(_str(o["path"]), _int(o.get("size") or 0), str(o.get("sha256") or "")) for o in v])


def _meta(v: Any) -> dict:
    if not isinstance(v, dict):
        raise TypeError("expected an object")
    return v


_CONVERT: dict[str, Callable[[Any], Any]] = {
    "time": _float, "start": _float, "end": _float,
    "task": _name, "graph": _str, "namespace": _str, "by": _name, "reason": _str, "error": str,
    "worker": lambda v: sys.intern(str(v)),
    "log": str, "host": str, "fingerprint": _str,
    "attempt": _int, "tasks": _int, "todo": _int, "pid": _int, "done": _int, "failed": _int,
    "retryable": _bool, "final": _bool, "interrupted": _bool,
    "outputs": _outputs, "meta": _meta,
}
# Fields that may be null or left out of a line (then None, or the field's default).
_OPTIONAL = {"worker", "log", "host", "pid", "start", "end", "fingerprint", "error"}
_REQUIRED, _NONE, _DEFAULT = "required", "none", "default"  # what a field left out (or null) becomes


def _plan(cls: type[Event]) -> tuple[tuple[str, Callable[[Any], Any], str], ...]:
    out = []
    for f in fields(cls):  # type: ignore[arg-type]
        has_default = f.default is not MISSING or f.default_factory is not MISSING
        out.append((f.name, _CONVERT[f.name], _DEFAULT if has_default else _NONE if f.name in _OPTIONAL else _REQUIRED))
    return tuple(out)


_PLANS = {cls: _plan(cls) for cls in EVENT_TYPES.values()}


def _upgrade_v1(data: dict) -> dict:
    """A schema-1 line (the raw dict the first executor wrote) in schema-2 terms."""
    out = dict(data)
    name = data.get("event")
    if name == "run":
        out.setdefault("namespace", "")  # before namespaces, every job used OUTPUT/.farm itself
    elif name == "submit":
        out.setdefault("attempt", 0)
    elif name == "done":
        meta = data.get("meta") if isinstance(data.get("meta"), dict) else {}
        out["meta"] = {k: v for k, v in meta.items() if k != "fingerprint"}
        out["fingerprint"] = meta.get("fingerprint")
        out.setdefault("attempt", 0)
    elif name == "failed":
        out.setdefault("attempt", 0)
        if isinstance(data.get("end"), (int, float)):  # the first executor's failure time
            out["time"] = data["end"]
    out["v"] = SCHEMA_VERSION
    return out
