"""``farm report``: write one self-contained HTML page about a job (thumbnails, failures, timeline)."""
from __future__ import annotations

import click

from .errors import handle_errors


@click.command("report")
@click.argument("output", type=click.Path(exists=True, file_okay=False))
@click.option("-o", "--out", "path", type=click.Path(dir_okay=False), help="where to write the page (default OUTPUT/report.html)")
@click.option("--size", type=click.IntRange(min=16, max=1024), default=160, show_default=True,
              help="longer side of the thumbnails in pixels")
@click.option("--link-thumbs", is_flag=True,
              help="refer to the thumbnails cached in OUTPUT/.farm/<job>/thumbs/ instead of embedding them (big jobs)")
@click.option("--job", metavar="NAME", help="which job, when OUTPUT holds several (their names are listed)")
@handle_errors
def command(output, path, size, link_thumbs, job):
    """Write an HTML page about the job in OUTPUT.

    A summary, a thumbnail of every finished frame, the failures with their
    logs, and a per-worker timeline of the tasks; one self-contained file.
    """
    from ..report import write_report

    info = write_report(output, path, size=size, link=link_thumbs, job=job)
    note = f", {len(info.unreadable)} unreadable" if info.unreadable else ""
    click.echo(f"wrote {info.path}: {_n(info.thumbnails, 'frame')}{note}, {_n(info.failures, 'failure')}, "
               f"{_n(info.bars, 'task')} on the timeline")


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"
