"""``farm studio``: sketch terrain and plan the flight in a browser (a local page over the sketch library)."""
from __future__ import annotations

import os
import sys

import click

from .errors import EXIT_INPUT, handle_errors


def _view_size(value: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 960x540, got {value!r}", param_hint="--view") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise click.BadParameter(f"expected 16 to 4096 pixels each way, got {value}", param_hint="--view")
    return w, h


@click.command("studio")
@click.argument("source", required=False, type=click.Path(dir_okay=False))
@click.option("--fbm", type=int, default=None, metavar="SEED",
              help="Start from a generated fBm terrain of this seed (else a flat one) when no SOURCE is given.")
@click.option("--size", type=int, default=257, show_default=True, help="Grid points along x of a flat or fBm start.")
@click.option("--rows", type=int, default=None, help="Grid points along y (default --size).")
@click.option("--cell", type=float, default=30.0, show_default=True, help="Grid spacing in metres of a flat or fBm start.")
@click.option("--height", "relief", type=float, default=200.0, show_default=True,
              help="Relief in metres of an fBm start.")
@click.option("--altitude", type=float, default=0.0, show_default=True, help="Height in metres of a flat start.")
@click.option("--folder", type=click.Path(file_okay=False), default=".", show_default=True,
              help="Folder the page saves into (strokes, terrain, image, spec, .tgs); made if missing.")
@click.option("--view", "view", default="960x540", show_default=True, metavar="WxH",
              help="Size of the sketch view (the image the strokes are drawn over) for a new sketch.")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="Port on 127.0.0.1 (0: a free one).")
@click.option("--no-browser", is_flag=True, help="Print the URL only; do not open a browser.")
@handle_errors
def command(source, fbm, size, rows, cell, relief, altitude, folder, view, port, no_browser):
    """Open the studio over SOURCE (a terrain file or a job spec), or over a flat or fBm terrain.

    The page sketches mountains, valleys, rivers and smoothing strokes over the
    view (the same edits as `farm terrain sketch`), adds noise, plans the camera
    keyframes on a map and exports strokes, terrain, image, a job spec and a
    .tgs script into --folder. The URL carries an access token; stop with Ctrl-C.
    """
    from studio.errors import StudioError
    from studio.server import Server
    from studio.start import open_session

    try:
        session = open_session(source, fbm=fbm, size=size, rows=rows, cell=cell, height=relief, altitude=altitude,
                               view=_view_size(view))
        os.makedirs(folder, exist_ok=True)
        server = Server(session, folder, port=port)
    except StudioError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_INPUT)
    click.echo(f"farm studio: {session.base.describe()}; saving into {os.path.realpath(folder)}")
    click.echo(f"    {server.url}")
    click.echo("stop with Ctrl-C", err=True)
    sys.stdout.flush()
    if not no_browser:
        _open(server.url)
    server.serve_forever()


def _open(url: str) -> None:
    """Open the page when this machine has a browser to open it with (none: the printed URL is enough)."""
    import webbrowser

    try:
        webbrowser.get()
    except webbrowser.Error:
        return
    webbrowser.open(url)
