"""``farm status``: where a job stands, read from its output directory (safe while it runs)."""
from __future__ import annotations

import json
import sys
import time

import click

from .errors import EXIT_INPUT, handle_errors


@click.command("status")
@click.argument("output", type=click.Path(exists=True, file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="print the status as one JSON object")
@click.option("--tasks", "with_tasks", is_flag=True, help="with --json: include every task's state and each execution")
@click.option("--watch", type=click.FloatRange(min=0.1), metavar="SECONDS",
              help="print again every SECONDS until the driver is no longer running")
@handle_errors
def command(output, as_json, with_tasks, watch):
    """Where the job in OUTPUT stands, even while it runs.

    Counts of done, failed, running, pending and blocked tasks (per kind), the
    frames done, each failure with its log, elapsed time, ETA and whether the
    driving process is alive. Reads only OUTPUT/.farm and OUTPUT/logs.
    """
    from ..status import NoJobError, format_status, job_status

    def show(clear: bool) -> str:
        st = job_status(output)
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
    except NoJobError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_INPUT)
    except KeyboardInterrupt:
        pass
