"""The tgs package's error tree and warning type.

Every error carries the script file and line it is about (when known) and
prints as ``file:line: what was expected``, the form compilers use, so that
editors can jump to it. As in every package of the project, the fields come
first and the message last; errors pickle cleanly (dask workers send them
back) and none is worth retrying.

Example
-------
>>> str(TgsParseError("a.tgs", 7, "CamPos expects 3 numbers, got 2"))
'a.tgs:7: CamPos expects 3 numbers, got 2'
>>> str(TgsOptionError("-n", "tweens must be a whole number"))
'-n: tweens must be a whole number'
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TgsError", "TgsParseError", "TgsWriteError", "TgsOptionError", "TgsWarning", "ScriptWarning"]


def _where(file: str | None, line: int | None) -> str:
    if file is None:
        return f"line {line}: " if line else ""
    return f"{file}:{line}: " if line else f"{file}: "


class TgsError(Exception):
    """Root of every error raised by ``tgs``.

    Parameters
    ----------
    file : str, optional
        The script (or output path) concerned.
    line : int, optional
        1-based line number in ``file``.
    message : str
        What went wrong / what was expected.
    """

    #: Bad input: a farm task that raises it fails at once instead of being retried.
    retryable = False

    def __init__(self, file: str | None, line: int | None, message: str):
        self.file = None if file is None else str(file)
        self.line = line
        self.message = message
        super().__init__(f"{_where(self.file, line)}{message}")

    def __reduce__(self):
        return (type(self), (self.file, self.line, self.message))


class TgsParseError(TgsError):
    """A script line could not be understood."""


class TgsWriteError(TgsError):
    """An output script or sidecar could not be written."""


class TgsOptionError(TgsError):
    """An option of tgs_interp (``option``, as the command line spells it) is out of range or does not fit."""

    def __init__(self, option: str, message: str):
        self.option = option
        super().__init__(None, None, f"{option}: {message}")
        self.message = message

    def __reduce__(self):
        return (type(self), (self.option, self.message))


class TgsWarning(UserWarning):
    """Issued (through :mod:`warnings`) for things a script does that tgs passes over."""


@dataclass(frozen=True)
class ScriptWarning:
    """One warning about a script line, kept in :attr:`tgs.script.Script.warnings`."""

    message: str
    file: str | None = None
    line: int | None = None

    def __str__(self) -> str:
        return f"{_where(self.file, self.line)}{self.message}"
