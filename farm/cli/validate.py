"""``farm validate``: every problem in a spec, with its YAML path and line."""
from __future__ import annotations

import sys

import click

from .errors import EXIT_INPUT, handle_errors


@click.command("validate")
@click.argument("spec", type=click.Path(dir_okay=False))
@handle_errors
def command(spec):
    """Check SPEC; print each problem and exit 2 if there are any."""
    from jobs import SpecValidationError

    from .. import load_spec

    try:
        job = load_spec(spec)
    except SpecValidationError as exc:
        for p in exc.problems:
            click.echo(str(p), err=True)
        click.echo(f"{len(exc.problems)} problem{'s' if len(exc.problems) != 1 else ''} in {spec}", err=True)
        sys.exit(EXIT_INPUT)
    click.echo(f"{spec}: valid ({len(job.frames)} frames, {job.view.kind} view, {job.terrain.kind} terrain, "
               f"{job.render.engine} renderer → {job.output})")
    for kind, d in job.deliver:
        what = f"{d.codec} movie" if kind == "movie" else f"{d.format} sequence"
        click.echo(f"  delivers {d.name}: {what}")
