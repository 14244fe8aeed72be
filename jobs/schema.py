"""Build frozen dataclasses from YAML values, reporting every problem with its path.

The job spec is a tree of small dataclasses owned by the packages that use
them (terrain sources, rigs, renderer settings). This module turns a mapping
into any of them generically, from the field types, defaults and metadata:

- ``metadata={"doc": "..."}`` documents the key (the spec reference is generated from it);
- ``metadata={"path": True}`` marks a file path, resolved relative to the spec file;
- ``metadata={"key": "from"}`` spells the YAML key differently from the field.

A dataclass may define ``validate(self) -> list[tuple[str, str]]`` for checks
across fields; each (field, message) becomes a problem at that field's path.

Every problem is reported in one go: ``validate`` also runs when some fields
were bad or missing, on an object built without ``__init__`` in which those
fields hold their defaults (None for required ones); what it says about them
is dropped, and an exception it raises there is ignored. So a check should
look at the fields it names and not rely on ``__post_init__``.
"""
from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import os
import types
import typing
from dataclasses import MISSING
from typing import Any, Literal, Mapping, Union

from .yamlsource import Located

__all__ = ["Builder", "yaml_key", "field_doc", "is_path_field", "describe_type", "suggest", "unknown_name"]


class _Invalid(Exception):
    """A value could not be converted; the problem has already been recorded."""


@functools.cache
def _construction_errors() -> tuple[type[BaseException], ...]:
    # What a spec dataclass may raise on a bad value: the packages' parameter errors
    # subclass ValueError; their roots are listed for those that do not.
    from projections.errors import ProjectionError
    from terrain.errors import TerrainError

    from .errors import SpecError

    return (ValueError, TypeError, ArithmeticError, SpecError, ProjectionError, TerrainError)



def yaml_key(f: dataclasses.Field) -> str:
    return f.metadata.get("key", f.name)


def field_doc(f: dataclasses.Field) -> str:
    return f.metadata.get("doc", "")


def is_path_field(f: dataclasses.Field) -> bool:
    return bool(f.metadata.get("path"))


def suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def describe_type(tp: Any) -> str:
    """A reader's name for a type: 'a number', 'a list of 3 numbers', …"""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if tp is bool:
        return "true or false"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (Union, types.UnionType):
        inner = [describe_type(a) for a in args if a is not type(None)]
        return " or ".join(inner) + (" (or null)" if type(None) in args else "")
    if origin in (tuple, list):
        if origin is tuple and args and args[-1] is not Ellipsis:
            kinds = {describe_type(a) for a in args}
            if len(kinds) == 1:
                return f"a list of {len(args)} {_plural(describe_type(args[0]))}"
            return f"a list of {len(args)} items"
        return f"a list of {_plural(describe_type(args[0]))}" if args else "a list"
    if origin in (dict, Mapping) or tp is dict:
        return "a mapping"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return getattr(tp, "__name__", str(tp))


def _plural(desc: str) -> str:
    for article in ("an ", "a "):
        if desc.startswith(article):
            desc = desc[len(article):]
            break
    return {"number": "numbers", "integer": "integers", "string": "strings", "mapping": "mappings"}.get(desc, desc)


def _show(value: object, limit: int = 60) -> str:
    """A value as a problem quotes it: short (a 1 MB string is not echoed back)."""
    if isinstance(value, (dict, list)):
        return "a mapping" if isinstance(value, dict) else "a list"
    text = "null" if value is None else repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...'" if isinstance(value, str) else text[:limit] + " ..."


class Builder:
    """Collects problems while converting YAML values of one document."""

    def __init__(self, source: Located, base_dir: str):
        self.source = source
        self.base_dir = base_dir
        self.problems: list = []

    def fail(self, path: str, message: str) -> None:
        self.problems.append(self.source.problem(path, message))

    # -- values -----------------------------------------------------------------------------
    def convert(self, value: Any, tp: Any, path: str, *, is_path: bool = False) -> Any:
        """Convert ``value`` to ``tp`` or record a problem and raise _Invalid."""
        origin = typing.get_origin(tp)
        args = typing.get_args(tp)
        if origin in (Union, types.UnionType):
            if value is None and type(None) in args:
                return None
            options = [a for a in args if a is not type(None)]
            if len(options) == 1:
                return self.convert(value, options[0], path, is_path=is_path)
            for option in options:  # first that fits, silently
                trial = Builder(self.source, self.base_dir)
                try:
                    return trial.convert(value, option, path, is_path=is_path)
                except _Invalid:
                    continue
            return self._bad(path, tp, value)
        if tp is Any:
            return value
        if origin is Literal:
            if value in args:
                return value
            self.fail(path, f"expected {describe_type(tp)}, got {_show(value)}" + suggest(value, args))
            raise _Invalid
        if dataclasses.is_dataclass(tp):
            return self.build(tp, value, path)
        if tp is bool:
            if isinstance(value, bool):
                return value
            return self._bad(path, tp, value)
        if tp is int:
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            if isinstance(value, float) and value.is_integer():
                return int(value)
            return self._bad(path, tp, value)
        if tp is float:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                if not math.isfinite(value):
                    self.fail(path, f"expected a finite number, got {value}")
                    raise _Invalid
                return float(value)
            return self._bad(path, tp, value)
        if tp is str:
            if isinstance(value, str):
                return self._resolve(value) if is_path else value
            if isinstance(value, (int, float)) and not isinstance(value, bool) and not is_path:
                return str(value)
            return self._bad(path, tp, value)
        if origin in (tuple, list):
            if not isinstance(value, list):
                return self._bad(path, tp, value)
            if origin is tuple and args and args[-1] is not Ellipsis:
                if len(value) != len(args):
                    self.fail(path, f"expected {describe_type(tp)}, got {len(value)} item{'s' if len(value) != 1 else ''}")
                    raise _Invalid
                item_types = list(args)
            else:
                item_types = [args[0] if args else Any] * len(value)
            out, ok = [], True
            for i, (item, item_tp) in enumerate(zip(value, item_types)):
                try:
                    out.append(self.convert(item, item_tp, f"{path}[{i}]", is_path=is_path))
                except _Invalid:
                    ok = False
            if not ok:
                raise _Invalid
            return tuple(out) if origin is tuple else out
        if origin in (dict, Mapping) or tp is dict:
            if isinstance(value, dict):
                return value
            return self._bad(path, tp, value)
        raise TypeError(f"jobs.schema cannot convert to {tp!r} at {path}")

    def _bad(self, path: str, tp: Any, value: Any):
        self.fail(path, f"expected {describe_type(tp)}, got {_show(value)}")
        raise _Invalid

    def _resolve(self, value: str) -> str:
        expanded = os.path.expanduser(value)
        return os.path.normpath(expanded if os.path.isabs(expanded) else os.path.join(self.base_dir, expanded))

    # -- dataclasses ---------------------------------------------------------------------------
    def build(self, cls: type, value: Any, path: str, *, skip: tuple[str, ...] = ()) -> Any:
        """A ``cls`` from the mapping ``value`` (keys in ``skip`` are the caller's)."""
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping, got {_show(value)}")
            raise _Invalid
        fields, by_key, hints = _layout(cls)
        ok = True
        for key in value:
            if key not in by_key and key not in skip:
                self.fail(_child(path, key), f"unknown key{suggest(key, list(by_key) + list(skip))}"
                          + ("" if suggest(key, by_key) else f" (expected one of: {', '.join(by_key)})"))
                ok = False
        kwargs = {}
        failed: set[str] = set()  # fields whose value was bad or missing
        for key, f in by_key.items():
            child = _child(path, key)
            if key not in value:
                if f.default is MISSING and f.default_factory is MISSING:
                    self.fail(child, f"missing required key ({describe_type(hints[f.name])})")
                    failed.add(f.name)
                continue
            try:
                kwargs[f.name] = self.convert(value[key], hints[f.name], child, is_path=is_path_field(f))
            except _Invalid:
                failed.add(f.name)
        if failed:
            # Still run the cross-field checks on the fields that did convert, so that every
            # problem is reported in one go; checks about the failed fields are dropped.
            self._check(_partial(cls, fields, kwargs), fields, path, skip_fields=failed)
            raise _Invalid
        try:
            obj = cls(**kwargs)
        except _construction_errors() as exc:
            self.fail(path, getattr(exc, "message", None) or str(exc))
            raise _Invalid from None
        if self._check(obj, fields, path) or not ok:  # an unknown key beside good values: check them too
            raise _Invalid
        return obj

    def _check(self, obj: Any, fields, path: str, skip_fields: set[str] | None = None) -> bool:
        """Record the problems ``obj.validate()`` finds; whether there were any."""
        check = getattr(obj, "validate", None)
        if obj is None or not callable(check):
            return False
        try:
            found = check() or []
        except Exception as exc:  # noqa: BLE001 - a partial object may trip its check anywhere
            if skip_fields is not None:  # best effort: the failed fields are already reported
                return False
            if not isinstance(exc, _construction_errors()):
                raise
            self.fail(path, getattr(exc, "message", None) or str(exc))
            return True
        reported = False
        for name, message in found:
            if skip_fields and name in skip_fields:
                continue
            key = next((yaml_key(f) for f in fields if f.name == name), name)
            self.fail(_child(path, key) if key else path, message)
            reported = True
        return reported

    def build_choice(self, registry: Mapping[str, type], value: Any, path: str, what: str,
                     extra: tuple[str, ...] = ()) -> tuple[str, Any]:
        """A section naming exactly one entry of ``registry`` as its key: ``{fbm: {...}}``.

        ``registry`` is any mapping of names to dataclasses, usually a lazy
        ``projections.registry.Registry``: only the named entry is imported.
        """
        if isinstance(value, str) and value in registry:
            value = {value: {}}
        elif isinstance(value, str):
            self.fail(path, unknown_name(what, value, registry, extra))
            raise _Invalid
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping with one {what} ({', '.join(registry)}), got {_show(value)}")
            raise _Invalid
        names = [k for k in value if k in registry]
        unknown = [k for k in value if k not in registry and k not in extra]
        for k in unknown:
            self.fail(_child(path, k), unknown_name(what, k, registry, extra))
        if len(names) != 1 and not unknown:
            got = ", ".join(names) if names else "none"
            self.fail(path, f"expected exactly one {what} ({', '.join(registry)}), got {got}")
        built = []
        for name in names:  # each named entry is checked, even beside a problem, so all are reported
            try:  # a lazy registry (projections.registry.Registry) imports the entry's module only now
                cls = registry[name]
            except (ImportError, AttributeError) as exc:  # its module, or a library it needs, is missing
                self.fail(_child(path, name), f"the {what} '{name}' cannot be loaded: {exc}")
                continue
            try:
                built.append((name, self.build(cls, value[name], _child(path, name))))
            except _Invalid:
                pass
        if len(names) != 1 or unknown or len(built) != 1:
            raise _Invalid
        return built[0]


def unknown_name(what: str, name: object, known, extra=()) -> str:
    """The one message for a name that is not in a registry, worded as ``projections.registry.UnknownName``
    words it everywhere else: the name, every option, then a close match (among ``extra`` keys too)."""
    from projections.registry import UnknownName

    text = str(UnknownName(what, name if isinstance(name, str) else _show(name), tuple(map(str, known))))
    return text if "did you mean" in text else text + suggest(name, extra)


@functools.lru_cache(maxsize=None)
def _layout(cls: type) -> tuple[list, dict, dict]:
    """(init fields, fields by YAML key, resolved type hints) of a dataclass; once per class (10,000 keyframes)."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    return fields, {yaml_key(f): f for f in fields}, typing.get_type_hints(cls)


def _partial(cls: type, fields, kwargs: dict) -> Any:
    """An instance of ``cls`` for its checks only: converted fields, defaults for the rest (None without one).

    Built without ``__init__``, so ``__post_init__`` does not run; the object never leaves the Builder.
    """
    obj = object.__new__(cls)
    for f in fields:
        if f.name in kwargs:
            v = kwargs[f.name]
        elif f.default is not MISSING:
            v = f.default
        elif f.default_factory is not MISSING:
            v = f.default_factory()
        else:
            v = None
        object.__setattr__(obj, f.name, v)
    return obj


def _child(path: str, key: object) -> str:
    return f"{path}.{key}" if path else str(key)
