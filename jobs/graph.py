"""The task graph: what to do, with no execution attached."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Iterator, Mapping

__all__ = ["Task", "TaskGraph", "to_jsonable"]


@dataclass(frozen=True)
class Task:
    """One unit of work: a plain function of its parameters and input files that writes its outputs.

    ``outputs`` are relative to the job's output directory. ``inputs`` are other
    tasks' outputs (relative) or absolute paths of files the spec names.
    ``intermediate`` outputs (cube faces, wide stereo eyes) may be deleted once
    everything that needs them is done. ``expect`` is the (width, height) an
    image output must have.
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
            seen.add(t.id)

    def __iter__(self) -> Iterator[Task]:
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def by_id(self) -> dict[str, Task]:
        return {t.id: t for t in self.tasks}

    def dependents(self) -> dict[str, list[str]]:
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


def to_jsonable(value: Any) -> Any:
    """Dataclasses, tuples and mappings → plain JSON values (the dataclass type name kept as ``type``)."""
    if is_dataclass(value) and not isinstance(value, type):
        out = {"type": type(value).__name__}
        for f in fields(value):
            out[f.name] = to_jsonable(getattr(value, f.name))
        return out
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, float):
        return round(value, 9)
    if hasattr(value, "tolist"):
        return value.tolist()
    return value
