"""``farm status``: where a job stands, read from its output directory (safe while it runs)."""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict

import click

from .errors import handle_errors


@click.command("status")
@click.argument("output", type=click.Path(exists=True, file_okay=False))
@click.option("--job", metavar="NAME", help="which job, when OUTPUT holds several (their names are listed)")
@click.option("--task", "task", metavar="ID", help="print the story of one task: every event, transition, worker, error")
@click.option("--json", "as_json", is_flag=True, help="print the status (or the story) as JSON")
@click.option("--tasks", "with_tasks", is_flag=True, help="with --json: include every task's state and each execution")
@click.option("--watch", type=click.FloatRange(min=0.1), metavar="SECONDS",
              help="print again every SECONDS until the driver is no longer running")
@handle_errors
def command(output, job, task, as_json, with_tasks, watch):
    """Where the job in OUTPUT stands, even while it runs.

    Counts of done, failed, running, pending and blocked tasks (per kind), the
    frames done, each failure with its log, elapsed time, ETA and whether the
    driving process is alive. With --task ID, that task's life instead.
    Reads only OUTPUT/.farm and OUTPUT/logs.
    """
    from ..status import format_status, format_story, job_status, task_story

    if task is not None:
        loaded, story = task_story(output, task, job=job)
        if as_json:
            click.echo(json.dumps({"task": task, "namespace": loaded.namespace,
                                   "story": [asdict(s) for s in story]}, indent=2))
        else:
            click.echo(format_story(loaded, task, story))
        return

    def show(clear: bool) -> str:
        st = job_status(output, job=job)
        if as_json:
            click.echo(json.dumps(st.to_dict(tasks=with_tasks), indent=None if watch else 2, default=str))
        else:
            if clear:
                click.clear()
            click.echo(format_status(st))
        return st.driver

    try:
        driver = show(False)
        while watch and driver in ("running", "unknown"):
            time.sleep(watch)
            driver = show(sys.stdout.isatty())
    except KeyboardInterrupt:
        pass
