"""``farm verify``: list the missing or broken outputs of a job."""
from __future__ import annotations

import sys

import click

from .errors import EXIT_FAILED, handle_errors


@click.command("verify")
@click.argument("output", type=click.Path(file_okay=False))
@click.option("--no-checksums", is_flag=True, help="skip comparing checksums with the journal (faster)")
@click.option("--job", metavar="NAME", help="which job, when OUTPUT holds several (their names are listed)")
@handle_errors
def command(output, no_checksums, job):
    """Check every output of the job in OUTPUT; exit 1 if any is missing or bad (then `farm run` redoes those)."""
    from jobs.frames import format_frames

    from ..verify import verify_job

    checked, findings = verify_job(output, checksums=not no_checksums, job=job)
    for f in findings:
        click.echo(f"{f.path}: {f.problem} (task {f.task})")
    if findings:
        frames = format_frames(sorted({f.frame for f in findings if f.frame is not None}))
        click.echo(f"{len(findings)} of {checked} outputs are missing or bad" + (f" (frames {frames})" if frames else ""), err=True)
        sys.exit(EXIT_FAILED)
    click.echo(f"all {checked} outputs verify")
