"""``farm terrain grid``: scattered spot heights → a heightfield file."""
from __future__ import annotations

import click

from terrain.gridding import GRIDDING_METHODS  # numpy only; SciPy loads when a method runs

from .errors import handle_errors


def _size(ctx, param, value):
    if value is None:
        return None
    try:
        nx, ny = (int(v) for v in value.lower().replace("×", "x").split("x"))
    except ValueError:
        raise click.BadParameter(f"expected COLSxROWS such as 513x257, got {value!r}") from None
    return (ny, nx)


def _origin(ctx, param, value):
    if value is None:
        return None
    try:
        x, y = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y in metres, got {value!r}") from None
    return (x, y)


@click.command("grid")
@click.argument("points_in", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("out", type=click.Path(dir_okay=False))
@click.option("-s", "--spacing", type=float, default=None, help="Grid spacing in metres.")
@click.option("--size", callback=_size, default=None, help="Grid points COLSxROWS (e.g. 513x257).")
@click.option("--origin", callback=_origin, default=None, help="World X,Y of grid point (0, 0) [SW corner of IN].")
@click.option("-m", "--method", type=click.Choice(list(GRIDDING_METHODS)), default="linear", show_default=True,
              help="linear: Delaunay barycentric; cubic: Clough–Tocher (C1 smooth).")
@handle_errors
def command(points_in, out, spacing, size, origin, method):
    """Grid the XYZ spot heights IN onto a regular grid and write the heightfield OUT (any format).

    Grid points outside the points' convex hull are no-data.
    """
    from terrain import write_heightfield
    from terrain.gridding import grid_spot_heights
    from terrain.points import read_spot_heights

    from .terrain import refuse_overlap

    if spacing is None and size is None:
        raise click.UsageError("give --spacing or --size")
    refuse_overlap([out], [points_in])
    hf = grid_spot_heights(read_spot_heights(points_in), spacing, shape=size, origin=origin, method=method)
    write_heightfield(out, hf)
    ny, nx = hf.shape
    holes = 0 if hf.nodata is None else int(hf.nodata.sum())
    lo, hi = hf.height_range()
    click.echo(f"{out}: {nx}×{ny} at {hf.spacing:g} m ({method}), heights {lo:.2f}..{hi:.2f} m, "
               f"{holes} no-data points outside the hull")
