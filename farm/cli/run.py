"""``farm run``: plan a spec and run what is missing on the cluster."""
from __future__ import annotations

import sys

import click

from .errors import exit_for, handle_errors


@click.command("run")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--scheduler", metavar="ADDRESS", help="an existing dask scheduler (tcp://host:8786), instead of the spec's cluster")
@click.option("--workers", type=click.IntRange(min=1), help="local worker processes (overrides the spec)")
@click.option("--threads", type=click.IntRange(min=1), help="threads per local worker (overrides the spec)")
@click.option("--retries", type=click.IntRange(min=0), help="times a failed task is tried again (overrides the spec)")
@click.option("--preview-every", type=click.IntRange(min=0), help="render every Nth frame first")
@click.option("--no-progress", is_flag=True, help="no progress bar")
@handle_errors
def command(spec, scheduler, workers, threads, retries, preview_every, no_progress):
    """Render SPEC: only the frames that are missing or broken in its output directory."""
    from jobs import plan

    from .. import execute, load_spec
    from .errors import EXIT_INTERRUPTED

    try:  # the run itself drains on Ctrl-C; before it starts there is nothing to keep
        job = load_spec(spec)
        graph = plan(job)
    except KeyboardInterrupt:
        click.echo("interrupted before anything ran", err=True)
        sys.exit(EXIT_INTERRUPTED)
    ex = job.execution
    result = execute(graph, job.output, job.cluster, scheduler=scheduler, workers=workers, threads=threads,
                     retries=ex.retries if retries is None else retries, allow_constant=ex.allow_constant,
                     preview_every=ex.preview_every if preview_every is None else preview_every, timeout=ex.timeout,
                     progress=not no_progress and sys.stderr.isatty())
    for line in _deliverables(graph, result, job.output):
        click.echo(line)
    click.echo(_summary(result, job.output))
    exit_for(result)


def _deliverables(graph, result, output: str) -> list[str]:
    """A line per ``deliver.*`` task: where the verified deliverable is, or why it was not made."""
    import os

    lines = []
    for t in graph:
        if t.kind != "deliver":
            continue
        name = t.id.removeprefix("deliver.")
        if t.id in result.failed:
            lines.append(f"not delivered: {name} (failed: see below)")
        elif t.id in result.blocked:
            lines.append(f"not delivered: {name} (blocked: a task it needs failed)")
        elif t.outputs and all(os.path.exists(os.path.join(output, o)) for o in t.outputs):
            where = t.outputs[0] if len(t.outputs) == 1 else os.path.dirname(t.outputs[0]) + "/"
            lines.append(f"delivered: {os.path.join(output, where)}")
    return lines


def _summary(result, output: str) -> str:
    if result.skipped == result.total:
        return f"nothing to do: all {result.total} tasks are done in {output}"
    parts = [f"{len(result.done)} done"]
    if result.skipped:
        parts.append(f"{result.skipped} already done")
    if result.failed:
        parts.append(f"{len(result.failed)} failed")
    if result.blocked:
        parts.append(f"{len(result.blocked)} blocked")
    return f"{', '.join(parts)} of {result.total} tasks in {result.seconds:.1f} s → {output}"
