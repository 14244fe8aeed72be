"""``farm status``: where a job stands, read from its output directory (safe while it runs)."""
from __future__ import annotations

import json
import sys

import click

from .errors import EXIT_INPUT, handle_errors


@click.command("status")
@click.argument("output", type=click.Path(exists=True, file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="print the status as one JSON object")
@click.option("--tasks", "with_tasks", is_flag=True, help="with --json: include every task's state and each execution")
@handle_errors
def command(output, as_json, with_tasks):
    """Summarise the job whose output directory is OUTPUT: done, failed, running, pending, blocked,
    frames done, failures with their logs, elapsed time, ETA and whether its driver is alive."""
    from ..status import NoJobError, format_status, job_status

    try:
        st = job_status(output)
    except NoJobError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_INPUT)
    if as_json:
        click.echo(json.dumps(st.to_dict(tasks=with_tasks), indent=2, default=str))
    else:
        click.echo(format_status(st))
