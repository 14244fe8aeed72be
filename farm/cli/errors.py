"""Turning the packages' errors into one-line messages and exit codes (no tracebacks)."""
from __future__ import annotations

import functools
import os
import sys

import click

# Input problems (bad spec, bad file, bad option) exit 2 like click's usage errors;
# a job that ran but did not finish everything exits 1.
EXIT_FAILED = 1
EXIT_INPUT = 2


def _input_error_types() -> tuple[type[BaseException], ...]:
    from farm.errors import FarmError
    from jobs.errors import SpecError
    from projections.errors import ProjectionError
    from terrain.errors import TerrainError

    from projections.registry import UnknownName

    # UnknownName: a name missing from any registry (renderer, source, rig, format, task kind); it lists the known ones.
    types: list[type[BaseException]] = [SpecError, ProjectionError, TerrainError, FarmError, UnknownName]
    try:
        from tgs.errors import TgsError

        types.append(TgsError)
    except ImportError:  # tgs may be absent in a partial checkout
        pass
    return tuple(types)


def handle_errors(fn):
    """Decorator for click commands: known errors become ``error: …`` on stderr and exit 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except _input_error_types() as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(EXIT_INPUT)
        except BrokenPipeError:
            # The reader went away (``farm plan --json | head``): nothing to say, and nothing more to write.
            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError):  # no real stdout (a test runner's)
                pass
            sys.exit(EXIT_FAILED)
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            click.echo(f"error: {where}{exc.strerror or exc}", err=True)
            sys.exit(EXIT_INPUT)

    return wrapper


EXIT_INTERRUPTED = 130


def exit_for(result) -> None:
    """After a run: list the failures, then exit 130 if interrupted, 1 if anything did not finish."""
    for tid, message in sorted(result.errors.items()):
        click.echo(f"failed: {tid}: {message}", err=True)
    if result.interrupted:
        click.echo("interrupted: run the same command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if not result.ok:
        sys.exit(EXIT_FAILED)
