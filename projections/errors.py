"""The projections package's error tree."""
from __future__ import annotations


class ProjectionError(Exception):
    """Root of every error raised by ``projections``."""

    #: Bad input: a farm task that raises it fails at once instead of being retried.
    retryable = False


class ImageIOError(ProjectionError):
    """An image could not be read or written; ``path`` names the file."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))
