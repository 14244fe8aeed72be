"""The delivery package's error tree.

Every error names what it is about first (a file path or a spec field), then says what was wrong;
each pickles cleanly (``__reduce__``) so a farm worker can hand it back. Bad input and failed
verification are deterministic: ``retryable = False``.
"""
from __future__ import annotations

__all__ = ["DeliveryError", "DeliveryInputError", "DeliverySpecError", "EncodeError", "VerificationError",
           "DeliveryWarning"]


class DeliveryError(Exception):
    """Root of every error raised by ``delivery``."""

    retryable = False


class DeliveryInputError(DeliveryError):
    """An input file (a frame, an audio track, a chunk) is missing or cannot be read; ``path`` names it."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class DeliverySpecError(DeliveryError, ValueError):
    """A deliverable's setting cannot be used; ``field`` names it (a ValueError too, as the spec builder expects)."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = str(field)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.field, self.message))


class EncodeError(DeliveryError):
    """The encoder or muxer refused or failed while writing ``path``."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class VerificationError(DeliveryError):
    """A deliverable at ``path`` failed verification; ``problems`` lists each failed check."""

    def __init__(self, path: str, problems: tuple[str, ...] | list[str]):
        self.path = str(path)
        self.problems = tuple(problems)
        self.message = "; ".join(self.problems)
        super().__init__(f"{path}: failed verification: {self.message}")

    def __reduce__(self):
        return (type(self), (self.path, self.problems))


class DeliveryWarning(UserWarning):
    """Something delivered but worth a look (an audio track whose length differs from the picture's)."""
