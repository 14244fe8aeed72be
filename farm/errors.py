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


class FrameQcError(FarmError):
    """A finished frame fails its picture checks (``qc: {requeue: true}``): retryable the first time, so
    another worker renders it once more, and final the second time."""

    def __init__(self, path: str, message: str, retryable: bool = True):
        super().__init__(f"{path}: {message}")
        self.path, self.message, self.retryable = path, message, retryable

    def __reduce__(self):
        return (type(self), (self.path, self.message, self.retryable))


class QcFailedError(FarmError):
    """A deliverable's frames fail the sequence checks: it is not made (the report at ``path`` says why)."""

    retryable = False

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class DeliverableError(FarmError):
    """A movie or image sequence could not be made, or failed its verification: nothing is left under its name.

    Deterministic (the same frames encode the same way): not retried.
    """

    retryable = False

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))
