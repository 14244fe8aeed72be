"""The renderers' error tree: one root, fields that survive pickling across dask workers."""
from __future__ import annotations

from ..errors import FarmError

__all__ = ["RenderError", "RenderTimeout", "RendererNotFound"]


class RenderError(FarmError):
    """A render task failed.

    ``path`` names the file involved (the output, the terrain or the program),
    ``returncode`` the renderer's exit status when a program ran, ``log`` the
    path of the task's log. ``retryable`` says whether running the same task
    again may succeed (a crash or a timeout may; a bad input will not).

    Example
    -------
    >>> import pickle
    >>> e = RenderError("no image written", path="/tmp/a.bmp", returncode=0)
    >>> pickle.loads(pickle.dumps(e)).path
    '/tmp/a.bmp'
    """

    retryable: bool = False

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        returncode: int | None = None,
        log: str | None = None,
        retryable: bool | None = None,
    ):
        parts = [f"{path}: {message}" if path else message]
        if returncode is not None:
            parts.append(f"exit status {returncode}")
        if log:
            parts.append(f"see {log}")
        super().__init__("; ".join(parts))
        self.message = message
        self.path = path
        self.returncode = returncode
        self.log = log
        if retryable is not None:
            self.retryable = retryable

    def __reduce__(self):
        return (
            _rebuild,
            (type(self), self.message, self.path, self.returncode, self.log, self.retryable),
        )


def _rebuild(cls, message, path, returncode, log, retryable):
    return cls(message, path=path, returncode=returncode, log=log, retryable=retryable)


class RenderTimeout(RenderError):
    """The renderer ran past its time limit and was killed (worth a retry)."""

    retryable = True


class RendererNotFound(RenderError):
    """The renderer's program could not be started (not installed, not on PATH)."""
