"""Safe YAML loading that remembers the line of every value.

``yaml.safe_load`` loses positions; composing the node tree keeps them, so
every problem can name its line. No object tags are ever constructed.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from .errors import Problem, SpecValidationError

__all__ = ["Located", "load_located"]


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


def _join(path: str, key: object) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def load_located(text: str, file: str) -> Located:
    """Parse ``text`` (the contents of ``file``) safely, recording lines; raise SpecValidationError."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        lines: dict[str, int] = {}
        problems: list[Problem] = []

        def walk(n: yaml.Node, path: str) -> object:
            lines[path] = n.start_mark.line + 1
            if n.tag not in _SAFE_TAGS:
                # Object tags (!!python/object …) are never constructed, and not silently dropped either.
                raise yaml.MarkedYAMLError(problem=f"the tag {n.tag} is not allowed in a job spec",
                                           problem_mark=n.start_mark)
            if isinstance(n, yaml.MappingNode):
                out: dict = {}
                for key_node, value_node in n.value:
                    key = loader.construct_object(key_node, deep=True)
                    child = _join(path, key)
                    if key in out:
                        problems.append(Problem(child, "this key appears twice", file, key_node.start_mark.line + 1))
                    out[key] = walk(value_node, child)
                    lines[child] = key_node.start_mark.line + 1  # a problem with a key is reported at the key
                return out
            if isinstance(n, yaml.SequenceNode):
                return [walk(v, _join(path, i)) for i, v in enumerate(n.value)]
            return loader.construct_object(n, deep=True)

        data = walk(node, "") if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise SpecValidationError([Problem("", f"not valid YAML: {exc.problem or exc}", file, line)]) from None
    except yaml.YAMLError as exc:
        raise SpecValidationError([Problem("", f"not valid YAML: {exc}", file)]) from None
    finally:
        loader.dispose()
    if problems:
        raise SpecValidationError(problems)
    return Located(data, file, lines)
