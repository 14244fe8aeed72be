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


class ProjectionParameterError(ProjectionError, ValueError):
    """A parameter of a camera, rig or projection is out of range; ``name`` names it.

    A ValueError too, so callers that caught the bare ValueError it replaces still do.
    """

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = str(name)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.name, self.message))
