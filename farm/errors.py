"""The farm package's error tree. Errors pickle cleanly across dask workers."""
from __future__ import annotations


class FarmError(Exception):
    """Root of every error raised by ``farm``."""

    #: Whether trying the same task again may succeed (a crash, a timeout) or not (bad input).
    retryable = True


class TaskInputError(FarmError):
    """A task cannot run with what it was given; retrying will not help."""

    retryable = False

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class OutputCheckError(FarmError):
    """A task finished but an output does not verify (missing, undecodable, wrong size, constant)."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class ClusterError(FarmError):
    """The cluster could not be started or reached."""

    retryable = False
