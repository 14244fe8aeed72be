"""``farm terrain thin``: Bourke's data reduction of a spot-height file."""
from __future__ import annotations

import os

import click

from .errors import handle_errors


@click.command("thin")
@click.argument("points_in", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("out", type=click.Path(dir_okay=False))
@click.option("-d", "--distance", type=float, required=True, help="No two kept points closer than this (m).")
@click.option("--height-tolerance", "dz", type=float, default=None,
              help="Keep more points where height varies: near points are redundant only if within this (m).")
@click.option("--min-distance", type=float, default=0.0, show_default=True,
              help="With --height-tolerance: points closer than this are always redundant (m).")
@handle_errors
def command(points_in, out, distance, dz, min_distance):
    """Thin the XYZ spot heights IN and write the kept ones to OUT.

    OUT is an XYZ file (.xyz/.csv/.txt), or a mesh (.obj/.ply/.stl) of the
    kept points' Delaunay TIN. Prints the number of points kept and of
    triangles they triangulate to.
    """
    from terrain.mesh import MESH_WRITERS, write_mesh
    from terrain.points import read_spot_heights, write_spot_heights
    from terrain.reduction import thin, thin_adaptive
    from terrain.tin import triangulate

    from .terrain import refuse_overlap

    refuse_overlap([out], [points_in])
    if dz is None and min_distance:
        raise click.UsageError("--min-distance needs --height-tolerance")
    pts = read_spot_heights(points_in)
    r = thin(pts, distance) if dz is None else thin_adaptive(pts, distance, dz, min_distance=min_distance)
    if os.path.splitext(out)[1].lower() in MESH_WRITERS:
        write_mesh(out, triangulate(r.points).to_mesh())
    else:
        write_spot_heights(out, r.points)
    click.echo(f"{out}: {r.summary()}")
