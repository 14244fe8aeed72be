"""The studio's error tree: what a request or a start-up input gets wrong, with where it went wrong.

Every error pickles cleanly (``__reduce__``) and is deterministic (``retryable = False``).
"""
from __future__ import annotations

__all__ = ["StudioError", "StudioInputError", "SaveNameError"]


class StudioError(Exception):
    """Root of every error raised by ``studio``."""

    retryable = False


class StudioInputError(StudioError, ValueError):
    """A request or a start-up input is not usable; ``field`` names what (a request field, a file, an option).

    Example
    -------
    >>> str(StudioInputError("keys[0].fov", "expected degrees in (0, 180), got 200"))
    'keys[0].fov: expected degrees in (0, 180), got 200'
    """

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}" if field else message)
        self.field = str(field)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.field, self.message))


class SaveNameError(StudioInputError):
    """A save name that would leave the chosen folder, or is not a plain file name."""

    def __init__(self, name: str, message: str):
        super().__init__("name", f"{name!r}: {message}")
        self.name = name
        self.message = message

    def __reduce__(self):
        return (type(self), (self.name, self.message))
