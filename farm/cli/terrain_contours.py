"""``farm terrain contours``: iso-lines of a heightfield as SVG, GeoJSON and a contour-map picture."""
from __future__ import annotations

import os

import click

from .errors import handle_errors

_KINDS = {".svg": "svg", ".geojson": "geojson", ".json": "geojson", ".png": "map", ".jpg": "map",
          ".tif": "map", ".tiff": "map"}


def _levels(ctx, param, value):
    if value is None:
        return None
    try:
        return [float(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated heights in metres, got {value!r}") from None


@click.command("contours")
@click.argument("terrain_in", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("outs", metavar="OUT...", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-i", "--interval", type=float, default=None, help="A contour every this many metres.")
@click.option("--levels", callback=_levels, default=None, help="Or these heights, e.g. 100,250,400.")
@click.option("--base", type=float, default=0.0, show_default=True, help="Levels are base + k·interval.")
@click.option("--width", type=click.IntRange(min=16), default=1200, show_default=True,
              help="Width in pixels of SVG and picture outputs.")
@click.option("--index-every", type=click.IntRange(min=1), default=5, show_default=True,
              help="Every this many intervals is an index contour, drawn heavier.")
@click.option("--labels", type=click.Choice(["none", "index", "all"]), default="index", show_default=True,
              help="Elevation labels in the lines of the SVG and the picture: on index contours, all, or none.")
@click.option("--label-size", type=click.FloatRange(min=1.0), default=11.0, show_default=True,
              help="Label text height in pixels.")
@click.option("--label-spacing", type=click.FloatRange(min=10.0), default=None,
              help="Pixels of line between labels [25 text heights].")
@handle_errors
def command(terrain_in, outs, interval, levels, base, width, index_every, labels, label_size, label_spacing):
    """Contour the heightfield IN; each OUT's extension picks what is written.

    .svg: the lines, north up, index contours heavier and labelled with their
    elevation (rotated to the line, the line cut under the text, never on a
    tight bend); .geojson/.json: a FeatureCollection, one MultiLineString per
    level (in the terrain's CRS when IN is georeferenced, else local metres);
    .png (or .jpg/.tif): a height-tinted contour map, labelled the same way.
    """
    from terrain import read_heightfield
    from terrain.contours import contour_lines, write_contour_map, write_contours_geojson, write_contours_svg

    from .terrain import refuse_overlap, with_sidecars

    refuse_overlap(outs, with_sidecars(terrain_in))
    if (interval is None) == (levels is None):
        raise click.UsageError("give --interval or --levels (one of them)")
    kinds = []
    for out in outs:
        ext = os.path.splitext(out)[1].lower()
        if ext not in _KINDS:
            raise click.BadParameter(f"{out}: unknown output extension {ext or '(none)'!r}; known: "
                                     f"{', '.join(sorted(_KINDS))}", param_hint="OUT")
        kinds.append(_KINDS[ext])
    hf = read_heightfield(terrain_in)
    cs = contour_lines(hf, interval, levels, base=base)
    label = {"labels": labels, "label_size": label_size, "label_spacing": label_spacing, "index_every": index_every}
    for out, kind in zip(outs, kinds):
        placed = ()
        if kind == "svg":
            placed = write_contours_svg(out, cs, width=width, **label)
        elif kind == "geojson":
            write_contours_geojson(out, cs, index_every=index_every, georef=hf.metadata.get("georef"))
        else:
            placed = write_contour_map(out, hf, cs, width=width, **label)
        click.echo(f"{out}: {len(cs.levels)} levels, {cs.n_lines} lines" + (f", {len(placed)} labels" if placed else ""))
