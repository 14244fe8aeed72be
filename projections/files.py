"""The one atomic file writer every package uses, and the checks that keep a tool off its own inputs.

A file is written under a temporary name beside its target and renamed over
it only when complete, so a reader (or a crash) never sees a partial file and
a failed write leaves the old file as it was. The temporary name carries the
writer's host and pid, so a later run can tell a leftover of a dead writer
from a file another live process is still writing (``stale_temporaries``).

It lives in ``projections`` because that is the lowest room every other one
may import (ARCHITECTURE.md); it uses only the standard library.
"""
from __future__ import annotations

import os
import re
import secrets
import socket
import time
from contextlib import contextmanager
from typing import Iterable, Iterator

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "same_file",
           "overlapping_paths", "stale_temporaries", "is_temporary", "pid_alive", "TEMP_MARK"]

#: Every temporary name contains this, and nothing else the farm writes does.
TEMP_MARK = ".farmtmp-"
_HOST = re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname())[:40] or "host"
_TEMP = re.compile(r"^\..*\.farmtmp-(?P<host>[A-Za-z0-9_-]+)-(?P<pid>\d+)-[A-Za-z0-9_]+(\.[A-Za-z0-9]+)?$")


@contextmanager
def atomic_path(path: str | os.PathLike, *, keep_extension: bool = True) -> Iterator[str]:
    """Yield a temporary path beside ``path``; when the block ends without error it replaces ``path``.

    On any exception (KeyboardInterrupt included) the temporary file is removed
    and ``path`` is left as it was. With ``keep_extension`` the temporary name
    ends in the target's extension, for writers that choose a format by it.
    The file is created 0666 less the umask, as ``open`` would make it.
    Raises ``OSError`` (with ``filename`` set to ``path``) when the folder cannot be written.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    ext = os.path.splitext(path)[1] if keep_extension else ""
    prefix = os.path.join(directory, f".{os.path.basename(path)}{TEMP_MARK}{_HOST}-{os.getpid()}-")
    os.makedirs(directory, exist_ok=True)
    for _ in range(100):
        tmp = f"{prefix}{secrets.token_hex(4)}{ext}"
        try:
            # Not mkstemp: it makes 0600 files, and reading the umask to fix that races with threads.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, path) from None
    else:
        raise OSError(17, "cannot find a free temporary name", path)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str, newline: str = "\n") -> None:
    """Write ``text`` with ``newline`` line ends ("\\r\\n" for Windows tools such as Terragen)."""
    data = text.replace("\r\n", "\n").replace("\n", newline).encode("utf-8")
    atomic_write_bytes(path, data)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file (the same inode when both exist, else the same real path)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def overlapping_paths(outputs: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike]) -> list[tuple[str, str]]:
    """The (output, input) pairs that name the same file: a command must refuse to run on any of them.

    Inputs are indexed once by inode and by real path, so checking 100,000 outputs is linear.
    """
    by_key: dict[object, list[str]] = {}
    for i in inputs:
        i = os.fspath(i)
        for key in _file_keys(i):
            by_key.setdefault(key, []).append(i)
    out = []
    for o in outputs:
        o = os.fspath(o)
        seen: set[str] = set()
        for key in _file_keys(o):
            for i in by_key.get(key, ()):
                if i not in seen:
                    seen.add(i)
                    out.append((o, i))
    return out


def _file_keys(path: str) -> list[object]:
    keys: list[object] = [os.path.realpath(path)]
    try:
        st = os.stat(path)
        keys.append((st.st_dev, st.st_ino))
    except OSError:
        pass
    return keys


def is_temporary(name: str) -> bool:
    """Whether a file name is one of ``atomic_path``'s temporary names."""
    return _TEMP.match(os.path.basename(name)) is not None


def stale_temporaries(root: str | os.PathLike, *, older_than: float = 3600.0) -> list[str]:
    """Temporary files under ``root`` whose writer is gone: a dead process on this host, or any
    host's file not touched for ``older_than`` seconds (a writer on another machine cannot be asked)."""
    out = []
    now = time.time()
    for directory, dirs, files in os.walk(os.fspath(root)):
        for name in files:
            m = _TEMP.match(name)
            if m is None:
                continue
            full = os.path.join(directory, name)
            try:
                age = now - os.path.getmtime(full)
            except OSError:
                continue
            if m["host"] == _HOST:
                if not pid_alive(int(m["pid"])) or age > older_than * 24:
                    out.append(full)
            elif age > older_than:
                out.append(full)
    return sorted(out)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
