"""The task graph: what to do, with no execution attached."""
from __future__ import annotations

import hashlib
import json
import os
from collections import abc
from dataclasses import dataclass, field, fields, is_dataclass
from functools import cached_property
from typing import Any, Iterator, Mapping

from .errors import GraphFileError

__all__ = ["Task", "TaskGraph", "to_jsonable", "fingerprints", "write_graph", "read_graph", "GraphFileError",
           "GRAPH_FORMAT"]

#: The first line of a graph file names its format and version.
GRAPH_FORMAT = "tgs-farm-graph"
GRAPH_VERSION = 2


@dataclass(frozen=True, slots=True)
class Task:
    """One unit of work: a plain function of its parameters and input files that writes its outputs.

    ``outputs`` are relative to the job's output directory. ``inputs`` are other
    tasks' outputs (relative) or absolute paths of files the spec names.
    ``intermediate`` outputs (cube faces, wide stereo eyes) may be deleted once
    everything that needs them is done. ``expect`` is the (width, height) an
    image output must have. ``order_only`` names deps (listed in ``deps`` too)
    that this task waits for but that do not make it what it is: their
    fingerprints stay out of its own (a movie chunk waits for the checks of
    the whole movie's frames, but only its own frames change it).
    """

    id: str
    kind: str
    frame: int | None
    params: Mapping[str, Any]
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    deps: tuple[str, ...] = ()
    intermediate: bool = False
    expect: tuple[int, int] | None = None
    priority: int = 0
    order_only: tuple[str, ...] = ()


@dataclass(frozen=True)
class TaskGraph:
    """Tasks in a valid execution order (every task after its dependencies)."""

    tasks: tuple[Task, ...]
    name: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for t in self.tasks:
            if t.id in seen:
                raise ValueError(f"task id {t.id!r} appears twice")
            missing = [d for d in t.deps if d not in seen]
            if missing:
                raise ValueError(f"task {t.id!r} depends on {missing}, which do not come before it")
            if t.order_only and not set(t.order_only) <= set(t.deps):
                raise ValueError(f"task {t.id!r}: order_only {sorted(set(t.order_only) - set(t.deps))} not in its deps")
            seen.add(t.id)

    def __iter__(self) -> Iterator[Task]:
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def by_id(self) -> dict[str, Task]:
        return self._by_id

    @cached_property
    def _by_id(self) -> dict[str, Task]:
        return {t.id: t for t in self.tasks}

    def dependents(self) -> dict[str, list[str]]:
        return self._dependents

    @cached_property
    def _dependents(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {t.id: [] for t in self.tasks}
        for t in self.tasks:
            for d in t.deps:
                out[d].append(t.id)
        return out

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in self.tasks:
            out[t.kind] = out.get(t.kind, 0) + 1
        return out

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(to_jsonable(self), indent=indent, sort_keys=False)

    def write_json(self, fh) -> None:
        """Write ``to_json(indent=None)``'s document to a text stream task by task, in bounded memory.

        Parameters shared by many tasks (the renderer, the terrain source) are converted once.
        """
        memo: dict[int, Any] = {}
        dumps = json.JSONEncoder(separators=(", ", ": ")).encode

        def convert(value: Any) -> Any:
            if type(value) in _PLAIN:
                return value
            key = id(value)
            if key not in memo:
                memo[key] = to_jsonable(value)
            return memo[key]

        names = [f.name for f in fields(Task)]
        fh.write('{"type": "TaskGraph", "tasks": [')
        for i, t in enumerate(self.tasks):
            row = {"type": "Task"}
            for name in names:
                v = getattr(t, name)
                row[name] = {str(k): convert(x) for k, x in v.items()} if name == "params" else to_jsonable(v)
            fh.write((", " if i else "") + dumps(row))
        fh.write(f'], "name": {dumps(self.name)}, "meta": {dumps(to_jsonable(self.meta))}}}\n')


def to_jsonable(value: Any) -> Any:
    """Dataclasses, tuples and mappings → plain JSON values (the dataclass type name kept as ``type``)."""
    kind = type(value)
    if kind in _PLAIN:
        return value
    if kind is float:
        return round(value, 9)
    if kind is tuple or kind is list:
        return [to_jsonable(v) for v in value]
    if kind is dict or isinstance(value, abc.Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if is_dataclass(value) and not isinstance(value, type):
        out = {"type": kind.__name__}
        for f in fields(value):
            out[f.name] = to_jsonable(getattr(value, f.name))
        return out
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, float):
        return round(value, 9)
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


_PLAIN = (str, int, bool, type(None))


def fingerprints(graph: TaskGraph) -> dict[str, str]:
    """For each task, a hash that changes when what it would produce changes (computed once per graph).

    It covers the task's kind, parameters and paths, the size and time of the
    files from outside the job it reads (a .ter edited in place), and the
    fingerprints of the tasks it depends on (but for ``order_only`` ones) — so
    a new terrain seed also re-renders every frame made from the old terrain.
    """
    cached = graph.__dict__.get("_fingerprints")
    if cached is None:
        cached = _fingerprints(graph)
        graph.__dict__["_fingerprints"] = cached  # a frozen dataclass still has a __dict__ for caches
    return cached


def _fingerprints(graph: TaskGraph) -> dict[str, str]:
    out: dict[str, str] = {}
    reprs: dict[int, str] = {}  # parameters shared by many tasks (the renderer, the source) are repr'd once

    def text_of(value: Any) -> str:
        key = id(value)
        r = reprs.get(key)
        if r is None:
            r = reprs[key] = repr(value)
        return r

    for t in graph.tasks:
        files = []
        for path in t.inputs:
            if os.path.isabs(path):
                try:
                    st = os.stat(path)
                    files.append((path, st.st_size, st.st_mtime_ns))
                except OSError:
                    files.append((path, None, None))
        # Spelled out so the text is exactly repr((kind, sorted(params.items()), ...)), as in earlier
        # versions: an upgrade must not make finished work look changed.
        params = "[" + ", ".join(f"({k!r}, {text_of(v)})" for k, v in sorted(t.params.items())) + "]"
        text = "(" + ", ".join((repr(t.kind), params, repr(t.inputs), repr(t.outputs), repr(t.expect), repr(files),
                                repr([out[d] for d in t.deps if d not in t.order_only]))) + ")"
        out[t.id] = hashlib.sha1(text.encode()).hexdigest()[:16]
    return out


_ROW = ("id", "kind", "frame", "inputs", "outputs", "deps", "intermediate", "expect", "priority")


def write_graph(graph: TaskGraph, path: str) -> None:
    """Write the graph's shape (no parameters) for readers that have no spec: status, verify, report.

    JSON lines: a header, then one short row per task, streamed, so a
    120,000-task graph is tens of MB written in well under a second instead
    of a single document of every parameter. Written atomically.
    """
    from projections.files import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        header = {"format": GRAPH_FORMAT, "version": GRAPH_VERSION, "name": graph.name,
                  "meta": to_jsonable(graph.meta), "tasks": len(graph.tasks), "row": list(_ROW)}
        fh.write(json.dumps(header) + "\n")
        dumps = json.JSONEncoder(separators=(",", ":")).encode
        for t in graph.tasks:
            fh.write(dumps([t.id, t.kind, t.frame, list(t.inputs), list(t.outputs), list(t.deps), t.intermediate,
                            list(t.expect) if t.expect else None, t.priority]) + "\n")


def read_graph(path: str) -> TaskGraph:
    """The graph that ``write_graph`` wrote, its tasks without parameters (``params`` is empty)."""
    try:
        fh = open(path, encoding="utf-8")
    except OSError as exc:
        raise GraphFileError(path, f"cannot read: {exc.strerror or exc}") from None
    with fh:
        try:
            header = json.loads(fh.readline())
        except ValueError:
            raise GraphFileError(path, "not a tgs-farm graph file") from None
        if not isinstance(header, dict) or header.get("format") != GRAPH_FORMAT:
            raise GraphFileError(path, "not a tgs-farm graph file")
        if header.get("version") != GRAPH_VERSION:
            raise GraphFileError(path, f"graph format version {header.get('version')!r}; this farm reads {GRAPH_VERSION}")
        tasks = []
        for n, line in enumerate(fh, start=2):
            try:
                tid, kind, frame, inputs, outputs, deps, inter, expect, prio = json.loads(line)
                tasks.append(Task(str(tid), str(kind), None if frame is None else int(frame), {}, tuple(inputs),
                                  tuple(outputs), tuple(deps), bool(inter), tuple(expect) if expect else None, int(prio)))
            except (ValueError, TypeError) as exc:
                raise GraphFileError(path, f"line {n}: damaged task row ({exc})") from None
    if len(tasks) != header.get("tasks"):
        raise GraphFileError(path, f"holds {len(tasks)} tasks, its header says {header.get('tasks')} (cut short?)")
    try:
        return TaskGraph(tuple(tasks), name=str(header.get("name") or ""), meta=header.get("meta") or {})
    except ValueError as exc:
        raise GraphFileError(path, str(exc)) from None
