"""The jobs package's error tree."""
from __future__ import annotations

from dataclasses import dataclass


class SpecError(Exception):
    """Root of every error about a job spec."""

    #: Bad input: a farm task that raises it fails at once instead of being retried.
    retryable = False


@dataclass(frozen=True)
class Problem:
    """One problem in a spec: where (YAML path, file, line) and what was expected."""

    path: str
    message: str
    file: str | None = None
    line: int | None = None

    def __str__(self) -> str:
        where = f" ({self.file}:{self.line})" if self.file and self.line else (f" ({self.file})" if self.file else "")
        return f"{self.path or '<spec>'}: {self.message}{where}"


class SpecValidationError(SpecError):
    """Every problem found in a spec at once."""

    def __init__(self, problems: list[Problem] | tuple[Problem, ...]):
        self.problems = tuple(problems)
        n = len(self.problems)
        head = f"{n} problem{'s' if n != 1 else ''} in the job spec:"
        super().__init__("\n".join([head] + [f"  {p}" for p in self.problems]))

    def __reduce__(self):
        return (type(self), (self.problems,))


class FrameRangeError(SpecError, ValueError):
    """A frame range string could not be parsed."""

    def __init__(self, text: str, message: str):
        super().__init__(f"frame range {text!r}: {message}")
        self.text = text
        self.message = message

    def __reduce__(self):
        return (type(self), (self.text, self.message))


class FrameCountError(FrameRangeError):
    """A frame range names more frames than the limit (refused before they are listed)."""

    def __init__(self, text: str, count: int, limit: int, at_least: bool = False):
        super().__init__(text, f"names {'at least ' if at_least else ''}{count} frames, more than the limit of {limit}")
        self.count = count
        self.limit = limit
        self.at_least = at_least

    def __reduce__(self):
        return (type(self), (self.text, self.count, self.limit, self.at_least))


class GraphFileError(SpecError):
    """A planned-graph file (``.farm/<job>/graph.jsonl``) is missing, foreign or damaged; ``path`` names it."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path, self.message = path, message

    def __reduce__(self):
        return (type(self), (self.path, self.message))
