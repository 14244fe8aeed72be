"""Terragen Classic (0.9) animation scripts: parse, model, write.

A script is a sequence of lines; each is a :class:`Command`, a :class:`Comment`
or a :class:`Blank`, and keeps its 1-based line number. Command names are
case-insensitive, arguments are separated by commas and/or spaces, paths are
in double quotes, and a ``;`` starts a comment (a whole line or the rest of a
command line). Unknown commands are kept verbatim and reported in
:attr:`Script.warnings`. Scripts are written with CRLF line ends, as Terragen
on Windows writes them.

Example
-------
>>> s = parse_script('InitAnim "out", 1\\nCamPos 1 2 3\\nCamH 90\\nFRend\\n', "a.tgs")
>>> [(f.frame, f.position, f.heading) for f in s.states()]
[(1, (1.0, 2.0, 3.0), 90.0)]
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Union

import numpy as np

from projections.files import atomic_write_text

from .errors import ScriptWarning, TgsError, TgsParseError, TgsWriteError
from .limits import MAX_FRAME_NUMBER, MAX_NUMBER, MAX_SCRIPT_BYTES

__all__ = [
    "Command", "Comment", "Blank", "Line", "Script", "COMMANDS",
    "parse_script", "read_script", "write_text_atomic", "format_number",
]

# name → argument kinds ("s" quoted string, "i" integer, "f" number) and how many are required.
COMMANDS: dict[str, tuple[str, int]] = {
    "InitAnim": ("si", 1),
    "CamPos": ("fff", 3),
    "TarPos": ("fff", 3),
    "CamH": ("f", 1),
    "CamP": ("f", 1),
    "CamB": ("f", 1),
    "Zoom": ("f", 1),
    "Exp": ("f", 1),
    "SunDir": ("ff", 2),
    "CloudPos": ("ff", 2),
    "CloudVel": ("ff", 2),
    # CamState x, y, z, heading, pitch, bank, zoom, exposure (Terragen's example.tgs documents it)
    "CamState": ("ffffffff", 8),
    "FRend": ("", 0),
}
_CANONICAL = {name.lower(): name for name in COMMANDS}
_KIND_WORD = {"s": "a quoted string", "i": "an integer", "f": "a number"}

DEFAULT_START_FRAME = 1
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)


def format_number(x: float) -> str:
    """The shortest decimal (no exponent) that reads back as exactly ``x``.

    >>> format_number(128.0), format_number(0.1), format_number(-2.5e-7)
    ('128', '0.1', '-0.00000025')
    """
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    return np.format_float_positional(float(x), trim="-")


@dataclass(frozen=True)
class Command:
    """One command line.

    ``name`` is the canonical spelling for known commands (``FRend`` for
    ``Frend``) and the spelling as written for unknown ones. ``args`` holds
    floats, ints and strings for known commands; for an unknown command it is
    empty and ``raw`` is written back verbatim.
    """

    name: str
    args: tuple = ()
    comment: str | None = None
    line: int = field(default=0, compare=False)
    raw: str | None = field(default=None, compare=False)

    @property
    def known(self) -> bool:
        return self.name in COMMANDS

    def to_text(self) -> str:
        """The line as written (without line end)."""
        if not self.known:
            if self.raw is None:
                raise TgsWriteError(None, self.line or None, f"unknown command {self.name!r} has no text to write")
            return self.raw
        parts = []
        for a in self.args:
            if isinstance(a, str):
                if '"' in a or "\n" in a or "\r" in a:
                    raise TgsWriteError(None, None,
                                        f"{self.name}: a string cannot contain quotes or line ends: {a!r}")
                parts.append(f'"{a}"')
            else:
                if not (math.isfinite(a) and abs(a) <= MAX_NUMBER):
                    # the reader refuses it, so a script with it could never be read back
                    raise TgsWriteError(None, self.line or None,
                                        f"{self.name}: {a} is out of range for a script (finite, within "
                                        f"±{MAX_NUMBER:.0e})")
                parts.append(format_number(a))
        text = self.name + (" " + ", ".join(parts) if parts else "")
        if self.comment is not None:
            text += " ;" + self.comment
        return text


@dataclass(frozen=True)
class Comment:
    """A whole-line comment; ``text`` is what follows the ``;``."""

    text: str
    line: int = field(default=0, compare=False)

    def to_text(self) -> str:
        if "\n" in self.text or "\r" in self.text:
            raise TgsWriteError(None, None, f"a comment cannot contain line ends: {self.text!r}")
        return ";" + self.text


@dataclass(frozen=True)
class Blank:
    """An empty line (kept so that a rewritten script keeps its layout)."""

    line: int = field(default=0, compare=False)

    def to_text(self) -> str:
        return ""


Line = Union[Command, Comment, Blank]


def _tokenise(text: str, file: str | None, lineno: int) -> tuple[list[tuple[str, bool]], str | None]:
    """Split a command line into (token, was_quoted) pairs and a trailing comment."""
    tokens: list[tuple[str, bool]] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "," or c.isspace():
            i += 1
        elif c == '"':
            j = text.find('"', i + 1)
            if j < 0:
                raise TgsParseError(file, lineno, "unterminated string: expected a closing double quote")
            tokens.append((text[i + 1:j], True))
            i = j + 1
        elif c == ";":
            return tokens, text[i + 1:]
        else:
            j = i
            while j < n and not (text[j] in ',;"' or text[j].isspace()):
                j += 1
            tokens.append((text[i:j], False))
            i = j
    return tokens, None


def _number(tok: str, quoted: bool, what: str, file, lineno, limit: float | None = MAX_NUMBER) -> float:
    if quoted or not _NUMBER.fullmatch(tok):
        raise TgsParseError(file, lineno, f"{what}: expected a number, got {tok!r}")
    v = float(tok)
    if not math.isfinite(v):
        raise TgsParseError(file, lineno, f"{what}: expected a finite number, got {tok!r}")
    if limit is not None and abs(v) > limit:
        raise TgsParseError(file, lineno,
                            f"{what}: {tok} is out of range: numbers in a script are limited to "
                            f"±{MAX_NUMBER:.0e}")
    return v


def _parse_line(text: str, file: str | None, lineno: int, warnings: list[ScriptWarning]) -> Line:
    stripped = text.lstrip()
    if not stripped.strip():
        return Blank(line=lineno)
    if stripped.startswith(";"):
        return Comment(stripped[1:], line=lineno)  # trailing spaces of a comment are kept
    tokens, comment = _tokenise(stripped, file, lineno)
    if not tokens:
        raise TgsParseError(file, lineno, f"expected a command name, got {stripped!r}")
    word, quoted = tokens[0]
    if quoted:
        raise TgsParseError(file, lineno, f"expected a command name, got the string \"{word}\"")
    name = _CANONICAL.get(word.lower())
    if name is None:
        warnings.append(ScriptWarning(f"unknown command {word!r} kept verbatim", file, lineno))
        return Command(word, (), None, line=lineno, raw=stripped.rstrip())
    kinds, required = COMMANDS[name]
    given = tokens[1:]
    if not (required <= len(given) <= len(kinds)):
        want = (f"{required}" if required == len(kinds) else f"{required} to {len(kinds)}")
        expected = ", ".join(_KIND_WORD[k] for k in kinds) or "no arguments"
        raise TgsParseError(file, lineno, f"{name} expects {want} argument(s) ({expected}), got {len(given)}")
    args: list = []
    for k, (tok, q) in zip(kinds, given):
        what = f"{name} argument {len(args) + 1}"
        if k == "s":
            args.append(tok)
        elif k == "i":
            v = _number(tok, q, what, file, lineno, limit=None)
            if v != int(v):
                raise TgsParseError(file, lineno, f"{what}: expected an integer frame number, got {tok!r}")
            if not 0 <= v <= MAX_FRAME_NUMBER:
                raise TgsParseError(file, lineno,
                                    f"{what}: frame number {tok} is out of range: frame numbers go from 0 "
                                    f"to {MAX_FRAME_NUMBER}")
            args.append(int(v))
        else:
            args.append(_number(tok, q, what, file, lineno))
    return Command(name, tuple(args), comment, line=lineno, raw=stripped.rstrip())


def parse_script(text: str, file: str | None = None) -> "Script":
    """Parse script text.

    Parameters
    ----------
    text : str
        The script; LF, CRLF or CR line ends.
    file : str, optional
        Name used in errors and warnings.

    Raises
    ------
    TgsParseError
        On the first bad line, with its file and line number.

    Examples
    --------
    >>> parse_script("Zoom 2\\nfrend").lines[1].name
    'FRend'
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    raw_lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if raw_lines and raw_lines[-1] == "":
        raw_lines.pop()
    warnings: list[ScriptWarning] = []
    lines = tuple(_parse_line(t, file, i, warnings) for i, t in enumerate(raw_lines, start=1))
    return Script(lines, file=file, warnings=tuple(warnings))


def read_script(path: str | os.PathLike) -> "Script":
    """Read and parse a .tgs file (UTF-8, falling back to Latin-1 for old Windows paths).

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "a.tgs")
    >>> _ = open(p, "w").write("CamH 10\\nFRend\\n")
    >>> read_script(p).states()[0].heading
    10.0
    """
    path = str(path)
    try:
        with open(path, "rb") as fh:
            # refused by its size before a byte is read; the bounded read covers pipes and growing files
            data = b"" if os.fstat(fh.fileno()).st_size > MAX_SCRIPT_BYTES else fh.read(MAX_SCRIPT_BYTES + 1)
            too_big = not data and os.fstat(fh.fileno()).st_size > MAX_SCRIPT_BYTES
    except OSError as e:
        raise TgsError(path, None, f"cannot read script: {e.strerror or e}") from None
    if too_big or len(data) > MAX_SCRIPT_BYTES:
        raise TgsError(path, None,
                       f"the script is larger than {MAX_SCRIPT_BYTES // 2**20} MiB; real scripts are kilobytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_script(text, path)


def write_text_atomic(path: str | os.PathLike, text: str, newline: str = "\r\n") -> None:
    """Write ``text`` through :func:`projections.files.atomic_write_text` (a temporary file renamed over
    ``path``: nothing partial is left, the file gets the usual mode 0666 & ~umask)."""
    try:
        atomic_write_text(path, text, newline=newline)
    except OSError as e:
        raise TgsWriteError(str(path), None, f"cannot write: {e.strerror or e}") from None


@dataclass(frozen=True)
class Script:
    """A parsed script: its lines in order, the file it came from, and warnings."""

    lines: tuple[Line, ...]
    file: str | None = None
    warnings: tuple[ScriptWarning, ...] = field(default=(), compare=False)

    @property
    def commands(self) -> tuple[Command, ...]:
        return tuple(ln for ln in self.lines if isinstance(ln, Command))

    @property
    def comments(self) -> tuple[Comment, ...]:
        return tuple(ln for ln in self.lines if isinstance(ln, Comment))

    def states(self) -> list:
        """The camera state at each FRend, in order (see :class:`tgs.state.FrameState`)."""
        from .state import run_script

        return run_script(self)

    def to_text(self) -> str:
        """The script text with CRLF line ends (and a final CRLF)."""
        return "".join(ln.to_text() + "\r\n" for ln in self.lines)

    def write(self, path: str | os.PathLike) -> None:
        """Write the script atomically with CRLF line ends."""
        write_text_atomic(path, self.to_text())
