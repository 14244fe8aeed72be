"""``farm terrain mesh``: a heightfield (or a TIN of spot heights) as an OBJ, PLY or STL mesh."""
from __future__ import annotations

import os

import click

from .errors import handle_errors


@click.command("mesh")
@click.argument("terrain_in", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("out", type=click.Path(dir_okay=False))
@click.option("--split", type=click.Choice(["2", "4"]), default="2", show_default=True,
              help="Triangles per grid cell: 2 (diagonal) or 4 (around an interpolated midpoint).")
@click.option("-z", "--exaggeration", type=float, default=1.0, show_default=True,
              help="Vertical exaggeration (z × factor).")
@click.option("--lod", type=click.IntRange(min=1), default=1, show_default=True,
              help="Write this many levels of detail, OUT_lod0 … (each halving the resolution).")
@click.option("--smooth-lod", is_flag=True, help="Low-pass (binomial) before each halving.")
@click.option("--tin", is_flag=True, help="IN is an XYZ spot-height file: write its Delaunay TIN.")
@click.option("--solid", is_flag=True, help="A closed solid for 3D printing: walls down from the rim and a flat base.")
@click.option("--base", type=float, default=None,
              help="Height of the solid's base in metres, before exaggeration [the lowest point less a tenth of the relief].")
@handle_errors
def command(terrain_in, out, split, exaggeration, lod, smooth_lod, tin, solid, base):
    """Write the terrain IN as a triangle mesh OUT (.obj, .ply or binary .stl).

    Every level of detail covers the terrain's full extent.
    """
    from terrain import read_heightfield
    from terrain.mesh import lod_meshes, write_mesh
    from terrain.points import read_spot_heights
    from terrain.tin import triangulate

    if base is not None and not solid:
        raise click.UsageError("--base applies to --solid")
    what = "closed solid, " if solid else ""

    if tin:
        if lod != 1:
            raise click.UsageError("--lod applies to heightfields, not to --tin")
        t = triangulate(read_spot_heights(terrain_in))
        write_mesh(out, t.to_mesh(), exaggeration, closed=solid, base=base)
        click.echo(f"{out}: {what}TIN of {len(t.points)} spot heights, {t.n_triangles} triangles")
        return
    hf = read_heightfield(terrain_in)
    stem, ext = os.path.splitext(out)
    for k, m in enumerate(lod_meshes(hf, lod, int(split), smooth=smooth_lod)):
        path = out if lod == 1 else f"{stem}_lod{k}{ext}"
        write_mesh(path, m, exaggeration, closed=solid, base=base)
        click.echo(f"{path}: {what}level {k}, {m.n_vertices} vertices, {m.n_faces} triangles on the surface, "
                   f"z × {exaggeration:g}")
