"""The one shape of every extension point: a named table of lazily imported entries.

Renderers, terrain sources, eroders, rigs and projections, image formats,
task kinds and deliverables are each a ``Registry``: a name maps to
``"module:attribute"``, imported the first time it is looked up, so listing
the names (validation, docs, "did you mean") imports nothing heavy. An
unknown name raises ``UnknownName`` listing the known ones. Adding an
extension is one module plus one ``add`` line (or one entry in the table),
after OpenTimelineIO's plugin manifest.

Example
-------
>>> kinds = Registry("colour", {"grey": "builtins:str"})
>>> kinds["grey"] is str
True
>>> try:
...     kinds["gray"]
... except UnknownName as exc:
...     print(exc)
unknown colour 'gray' (known: grey); did you mean 'grey'?
"""
from __future__ import annotations

import difflib
import importlib
from collections.abc import Mapping
from typing import Any, Iterator

__all__ = ["Registry", "UnknownName", "DuplicateName", "lazy_exports"]


class UnknownName(KeyError):
    """A name that is not in a registry; ``known`` lists the names that are.

    A KeyError, so ``registry.get(name, default)`` and ``name in registry`` behave as for a dict.
    """

    retryable = False

    def __init__(self, kind: str, name: str, known: tuple[str, ...]):
        self.kind, self.name, self.known = kind, str(name), tuple(known)
        close = difflib.get_close_matches(self.name, self.known, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        super().__init__(f"unknown {kind} '{name}' (known: {', '.join(self.known) or 'none'}){hint}")

    def __str__(self) -> str:  # KeyError-like classes quote their message; this one reads as a sentence
        return self.args[0]

    def __reduce__(self):
        return (type(self), (self.kind, self.name, self.known))


class DuplicateName(ValueError):
    """Two extensions registered under one name (a programming error, found at import)."""

    retryable = False

    def __init__(self, kind: str, name: str):
        self.kind, self.name = kind, name
        super().__init__(f"{kind} '{name}' is registered twice")

    def __reduce__(self):
        return (type(self), (self.kind, self.name))


class Registry(Mapping):
    """``name → "module:attribute"``, imported on first lookup; a read-only mapping of the loaded objects.

    ``names()``, ``in``, ``len`` and iteration never import anything.
    """

    def __init__(self, kind: str, entries: Mapping[str, str | Any] | None = None):
        self.kind = kind
        self._targets: dict[str, str | Any] = {}
        self._loaded: dict[str, Any] = {}
        for name, target in (entries or {}).items():
            self.add(name, target)

    def add(self, name: str, target: str | Any) -> None:
        """Register ``name`` as ``"module:attribute"`` (or an object, for extensions built at run time)."""
        if name in self._targets:
            raise DuplicateName(self.kind, name)
        self._targets[name] = target
        if not isinstance(target, str):
            self._loaded[name] = target

    def names(self) -> tuple[str, ...]:
        return tuple(self._targets)

    def target(self, name: str) -> str:
        """Where ``name`` lives, as ``"module:attribute"``, without importing it."""
        t = self._lookup(name)
        if isinstance(t, str):
            return t
        owner = t if hasattr(t, "__qualname__") else type(t)  # a class or function, else an instance
        return f"{owner.__module__}:{owner.__qualname__}"

    def _lookup(self, name: str):
        try:
            return self._targets[name]
        except (KeyError, TypeError):  # TypeError: an unhashable "name" from a bad spec
            raise UnknownName(self.kind, name if isinstance(name, str) else repr(name), self.names()) from None

    def __getitem__(self, name: str) -> Any:
        if isinstance(name, str) and name in self._loaded:
            return self._loaded[name]
        target = self._lookup(name)
        module, _, attribute = target.partition(":")
        value = importlib.import_module(module)
        for part in attribute.split(".") if attribute else ():
            value = getattr(value, part)
        self._loaded[name] = value
        return value

    def __contains__(self, name: object) -> bool:
        try:
            return name in self._targets
        except TypeError:
            return False

    def __iter__(self) -> Iterator[str]:
        return iter(self._targets)

    def __len__(self) -> int:
        return len(self._targets)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {', '.join(self._targets)})"


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]], namespace: dict):
    """PEP 562 for a package's ``__init__``: ``exports`` maps a submodule to the names it gives the
    package, each imported on first use. Returns ``(__all__, __getattr__, __dir__)``.

    A package whose public API spans heavy modules (numba kernels, OpenImageIO, dask) stays cheap
    to import for the commands that need none of them (``farm validate``, planning).
    """
    where = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str):
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return [name for names in exports.values() for name in names], __getattr__, __dir__
