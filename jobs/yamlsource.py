"""Safe YAML loading that remembers the line of every value.

``yaml.safe_load`` loses positions; composing the node tree keeps them, so
every problem can name its line. No object tags are ever constructed.

Hostile or broken input never gets further than a problem naming the file
and line: bytes that are not UTF-8 (a UTF-16 byte-order mark is named as
such), control characters, lists or mappings used as keys, recursive aliases,
nesting deeper than :data:`MAX_DEPTH`, and aliases that expand the document
beyond :data:`MAX_ALIAS_VALUES` values ("billion laughs") — the last is found
by sizing the composed node graph, which shares aliased nodes, before
anything is expanded.
"""
from __future__ import annotations

import codecs
from dataclasses import dataclass, field

import yaml

from .errors import Problem, SpecValidationError

__all__ = ["Located", "load_located", "decode_spec_bytes", "MAX_DEPTH", "MAX_ALIAS_VALUES"]

#: Deepest nesting of lists and mappings a spec may have (real specs use about 5).
MAX_DEPTH = 64
#: Most values that aliases (``*name``) may add to a document when expanded.
MAX_ALIAS_VALUES = 100_000

_BOMS = (  # longest first: a UTF-32-LE mark starts with the UTF-16-LE one
    (codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"),
)


@dataclass(frozen=True)
class Located:
    """A parsed YAML document plus the line (1-based) of each YAML path in it."""

    data: object
    file: str
    lines: dict[str, int] = field(default_factory=dict)

    def line(self, path: str) -> int | None:
        # A missing key is reported at its parent mapping's line.
        while path:
            if path in self.lines:
                return self.lines[path]
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""
        return self.lines.get("")

    def problem(self, path: str, message: str) -> Problem:
        return Problem(path, message, self.file, self.line(path))


_SAFE_TAGS = {f"tag:yaml.org,2002:{t}" for t in ("str", "int", "float", "bool", "null", "map", "seq", "timestamp")}


def decode_spec_bytes(data: bytes, file: str) -> str:
    """The text of a spec file, which must be UTF-8 (a UTF-8 byte-order mark is allowed)."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise SpecValidationError([Problem("", f"the file is {name} (it starts with a {name} byte-order mark); "
                                                   "expected UTF-8: save it as UTF-8", file, 1)])
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    if data[1:200:2].count(0) > 10 or data[0:200:2].count(0) > 10:  # ASCII text in UTF-16 without its mark
        line = data[: data.index(0)].count(b"\n") + 1
        raise SpecValidationError([Problem("", "every other byte is 0: the file looks like UTF-16 (without a "
                                               "byte-order mark); expected UTF-8: save it as UTF-8", file, line)])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise SpecValidationError([Problem("", f"byte 0x{data[exc.start]:02x} at offset {exc.start} is not UTF-8; "
                                               "expected a UTF-8 text file", file, line)]) from None


class _Refused(Exception):
    """The document is refused before it is expanded; ``line`` is where (1-based)."""

    def __init__(self, message: str, line: int | None):
        super().__init__(message)
        self.message = message
        self.line = line


class _SpecLoader(yaml.SafeLoader):
    """A SafeLoader whose composer refuses nesting deeper than MAX_DEPTH (the composer recurses)."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels of lists and mappings",
                               self.peek_event().start_mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _loader(text: str) -> yaml.SafeLoader:
    """libyaml's safe loader when PyYAML has it (five times faster on a long keyframe list), else ours.

    libyaml refuses nesting deeper than 1000 levels itself; the pure-Python composer recurses,
    so _SpecLoader stops it at MAX_DEPTH. _check_size applies MAX_DEPTH to both.
    """
    c_loader = getattr(yaml, "CSafeLoader", None)
    try:
        text.encode("utf-8")  # libyaml takes UTF-8; a lone surrogate is the pure reader's to name
    except UnicodeEncodeError:
        c_loader = None
    return c_loader(text) if c_loader is not None else _SpecLoader(text)


def _check_size(root: yaml.Node) -> None:
    """Refuse nesting past MAX_DEPTH, recursive aliases and alias expansion past MAX_ALIAS_VALUES,
    without expanding anything.

    Aliased nodes are shared in the composed graph, so the expanded size of
    every node is computed once (memoised) from its children's sizes.
    """
    sizes: dict[int, int] = {}
    distinct = 0
    open_nodes: set[int] = set()
    biggest: tuple[int, yaml.Node | None] = (0, None)  # the largest node used more than once

    def size(n: yaml.Node, depth: int = 1) -> int:
        nonlocal distinct, biggest
        if depth > MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels of lists and mappings", n.start_mark.line + 1)
        key = id(n)
        if key in open_nodes:
            raise _Refused("an alias refers to a list or mapping that contains it (a recursive alias)",
                           n.start_mark.line + 1)
        if key in sizes:
            if sizes[key] > biggest[0]:
                biggest = (sizes[key], n)
            return sizes[key]
        distinct += 1
        open_nodes.add(key)
        total = 1
        if isinstance(n, yaml.MappingNode):
            total += sum(size(k, depth + 1) + size(v, depth + 1) for k, v in n.value)
        elif isinstance(n, yaml.SequenceNode):
            total += sum(size(v, depth + 1) for v in n.value)
        open_nodes.discard(key)
        sizes[key] = total
        return total

    expanded = size(root)
    if expanded - distinct > MAX_ALIAS_VALUES:
        node = biggest[1]
        where = f"; the anchor at line {node.start_mark.line + 1} alone stands for {biggest[0]} values" if node else ""
        raise _Refused(f"aliases expand this document to {expanded} values, more than the {MAX_ALIAS_VALUES} "
                       f"that aliases may add{where}", node.start_mark.line + 1 if node else None)


def _join(path: str, key: object) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _reader_error(text: str, exc: yaml.reader.ReaderError) -> tuple[yaml.reader.ReaderError, int]:
    """The pure-Python reader's view of a bad character (libyaml counts bytes), and its line."""
    try:
        yaml.reader.Reader(text)
    except yaml.reader.ReaderError as exact:
        exc = exact
    return exc, text[: max(exc.position, 0)].count("\n") + 1


def load_located(text: str, file: str) -> Located:
    """Parse ``text`` (the contents of ``file``) safely, recording lines; raise SpecValidationError."""
    problems: list[Problem] = []
    loader = None
    try:
        loader = _loader(text)  # the reader checks for control characters here
        node = loader.get_single_node()
        if node is not None:
            _check_size(node)
        lines: dict[str, int] = {}

        def scalar(n: yaml.Node) -> object:
            try:
                return loader.construct_object(n, deep=True)
            except (ValueError, TypeError, OverflowError, AttributeError) as exc:  # !!timestamp 2020-13-45, 5000 digits
                raise yaml.MarkedYAMLError(problem=f"cannot read the value {n.value[:40]!r} ({exc})",
                                           problem_mark=n.start_mark) from None

        def walk(n: yaml.Node, path: str) -> object:
            lines[path] = n.start_mark.line + 1
            if n.tag not in _SAFE_TAGS:
                # Object tags (!!python/object …) are never constructed, and not silently dropped either.
                what = "merge keys (<<)" if n.tag == "tag:yaml.org,2002:merge" else f"the tag {n.tag}"
                raise yaml.MarkedYAMLError(problem=f"{what} are not allowed in a job spec" if "<<" in what
                                           else f"{what} is not allowed in a job spec", problem_mark=n.start_mark)
            if isinstance(n, yaml.MappingNode):
                out: dict = {}
                for key_node, value_node in n.value:
                    if not isinstance(key_node, yaml.ScalarNode):
                        kind = "a list" if isinstance(key_node, yaml.SequenceNode) else "a mapping"
                        problems.append(Problem(path, f"a key must be a name, not {kind}", file,
                                                key_node.start_mark.line + 1))
                        continue
                    if key_node.tag not in _SAFE_TAGS:
                        walk(key_node, path)  # refuses the tag with its line
                    key = scalar(key_node)
                    child = _join(path, key)
                    if key in out:
                        problems.append(Problem(child, "this key appears twice", file, key_node.start_mark.line + 1))
                    out[key] = walk(value_node, child)
                    lines[child] = key_node.start_mark.line + 1  # a problem with a key is reported at the key
                return out
            if isinstance(n, yaml.SequenceNode):
                return [walk(v, _join(path, i)) for i, v in enumerate(n.value)]
            return scalar(n)

        data = walk(node, "") if node is not None else None
    except _Refused as exc:
        raise SpecValidationError([Problem("", f"refused: {exc.message}", file, exc.line)]) from None
    except yaml.reader.ReaderError as exc:
        exc, line = _reader_error(text, exc)
        what = f"the character {chr(exc.character)!r} (U+{exc.character:04X})" if isinstance(exc.character, int) \
            else f"the byte {exc.character!r}"
        raise SpecValidationError([Problem("", f"not valid YAML: {what} is not allowed in YAML text "
                                               f"({exc.reason})", file, line)]) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        if exc.problem == "exceeded maximum nesting depth":  # libyaml's own limit (1000), past ours
            raise SpecValidationError([Problem("", f"refused: nested deeper than {MAX_DEPTH} levels of lists and "
                                                   "mappings", file, line)]) from None
        raise SpecValidationError([Problem("", f"not valid YAML: {exc.problem or exc}", file, line)]) from None
    except yaml.YAMLError as exc:
        raise SpecValidationError([Problem("", f"not valid YAML: {exc}", file)]) from None
    except RecursionError:  # a last guard: MAX_DEPTH keeps the composer and walk() well inside the stack
        raise SpecValidationError([Problem("", "refused: the document is nested too deeply", file)]) from None
    finally:
        if loader is not None:
            loader.dispose()
    if problems:
        raise SpecValidationError(problems)
    return Located(data, file, lines)
