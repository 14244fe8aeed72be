"""``farm terrain``: heightfield files (info, convert, generate) and CNC milling.

Other modules named ``farm/cli/terrain_*.py`` that define ``command`` become
subcommands of this group too (``farm terrain mesh`` …), so adding one is adding
a module.
"""
from __future__ import annotations

import dataclasses
import importlib
import os
import pkgutil
import typing

import click

from terrain.manifest import SOURCES  # names only: no source module is imported until one is used

from .errors import handle_errors

__all__ = ["command", "refuse_overlap", "with_sidecars"]


def with_sidecars(*paths: str | None) -> list[str]:
    """The files behind heightfield paths: each path and its ``<path>.json`` sidecar (images and .r16 read one,
    .r16 writes one)."""
    return [f for p in paths if p for f in (p, p + ".json")]


def refuse_overlap(outputs, inputs) -> None:
    """Exit 2, before anything is read or written, when an output is one of the inputs or named twice."""
    from projections.files import overlapping_paths, same_file

    outputs = [o for o in outputs if o]
    clash = overlapping_paths(outputs, [i for i in inputs if i])
    if clash:
        out, inp = clash[0]
        raise click.UsageError(f"the output {out} is also an input ({inp}): writing it would destroy the input; "
                               "choose another output name")
    for k, a in enumerate(outputs):
        for b in outputs[k + 1:]:
            if same_file(a, b):
                raise click.UsageError(f"two outputs are the same file ({a} and {b})")


def _floats(n: int):
    def parse(ctx, param, value):
        if value is None:
            return None
        try:
            parts = tuple(float(v) for v in str(value).replace("x", ",").split(","))
        except ValueError:
            raise click.BadParameter(f"expected {n} numbers separated by commas, got {value!r}") from None
        if len(parts) != n:
            raise click.BadParameter(f"expected {n} numbers separated by commas, got {value!r}")
        return parts

    return parse


@click.group("terrain")
def command() -> None:
    """Heightfield files (.ter .exr .png .tif .asc .r16 .xyz): inspect, convert, generate, mill."""


@command.command("info")
@click.argument("files", metavar="FILE...", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--source-crs", default=None, metavar="CRS",
              help="The CRS of a DEM that records none (XYZ, .asc without .prj): EPSG:4326 for lon/lat.")
@handle_errors
def info(files, source_crs):
    """Print each FILE's size, spacing and height range; for a DEM (GeoTIFF with a CRS, .hgt, .asc with
    .prj) its CRS, bounds in lon/lat, ground resolution at the centre and void count."""
    from terrain import read_info
    from terrain.geo.readers import is_dem

    for k, path in enumerate(files):
        if k:
            click.echo("")
        if source_crs or is_dem(path):
            from terrain.geo import dem_info

            click.echo(dem_info(path, source_crs=source_crs).describe())
        else:
            click.echo(read_info(path).describe())
            if path.lower().endswith(".exr"):
                for line in _exr_georef_lines(path):
                    click.echo(line)


def _exr_georef_lines(path: str) -> list[str]:
    """Where a terrain EXR that terrain.geo wrote lies (its tgsfarm:georef) and how many points were filled."""
    import numpy as np

    from terrain import read_exr
    from terrain.geo import local_to_lonlat

    hf = read_exr(path)
    g = hf.metadata.get("georef")
    if g is None:
        return []
    x0, y0, x1, y1 = hf.extent
    lon, lat = local_to_lonlat(g, np.array([x0, x1, x0, x1]), np.array([y0, y0, y1, y1]))
    out = [f"crs       {g.crs}, grid point (0, 0) at {g.offset[0]:.3f}, {g.offset[1]:.3f}",
           f"lon/lat   longitude {lon.min():.6f} .. {lon.max():.6f}, latitude {lat.min():.6f} .. {lat.max():.6f}"]
    if "filled" in hf.metadata:
        out.append(f"filled    {int(np.count_nonzero(hf.metadata['filled']))} points (voids filled)")
    return out


#: The formats that keep a terrain's georef (CRS and place) and its filled-voids mask.
_KEEP_GEOREF = (".exr", ".gtif", ".geotiff", ".tif", ".tiff", ".asc")
_KEEP_FILLED = (".exr",)


@command.command("convert")
@click.argument("src", metavar="IN...", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.argument("dst", metavar="OUT", type=click.Path(dir_okay=False))
@click.option("--spacing", type=float, default=None, help="Grid spacing in metres, overriding what IN says "
              "(for a DEM: the output spacing; default its finest ground resolution).")
@click.option("--height-range", callback=_floats(2), default=None, metavar="LO,HI",
              help="Heights of black and white for a 16-bit image or .r16 that does not record them.")
@click.option("--fill-nodata", type=float, default=None, metavar="METRES",
              help="Height to write at no-data points when OUT cannot mark them (.ter); without it such a "
                   "conversion is refused.")
@click.option("--crs", default=None, metavar="auto|utm|EPSG:…",
              help="Reproject a DEM to this metric CRS [auto: the file's own if projected in metres, else the UTM "
                   "zone of its centre]; any PROJ string or EPSG code.")
@click.option("--source-crs", default=None, metavar="CRS", help="The CRS of a DEM that records none (EPSG:4326 for lon/lat).")
@click.option("--resampling", type=click.Choice(["bilinear", "cubic", "cubic_spline", "lanczos", "nearest", "average"]),
              default=None, help="How a DEM is resampled when reprojected [bilinear].")
@click.option("--fill-voids/--no-fill-voids", default=None,
              help="Fill a DEM's voids (−32768, nodata, NaN) from their edges, as gdal_fillnodata [fill].")
@click.option("--max-fill-distance", type=float, default=None, metavar="CELLS",
              help="Fill voids at most this many cells from data [100].")
@click.option("--bbox", callback=_floats(4), default=None, metavar="W,S,E,N", help="Crop a DEM (lon/lat unless --bbox-crs).")
@click.option("--bbox-crs", default=None, metavar="CRS", help="The CRS of --bbox: EPSG:4326, target (metres), or any.")
@click.option("--size", type=int, default=None, help="Resample a DEM to this many grid points east-west.")
@click.option("--units", type=click.Choice(["auto", "m", "ft", "us-ft"]), default=None,
              help="A DEM's vertical units [auto: as the file says, else metres].")
@click.option("--exaggeration", type=float, default=None, help="Multiply a DEM's heights by this [1].")
@handle_errors
def convert(src, dst, spacing, height_range, fill_nodata, crs, source_crs, resampling, fill_voids, max_fill_distance,
            bbox, bbox_crs, size, units, exaggeration):
    """Convert the heightfield IN to OUT; both formats follow the extensions.

    A DEM (a GeoTIFF with a CRS, SRTM .hgt, .asc with .prj, or several tiles
    given as IN...) is reprojected to metres (terrain.geo) and OUT keeps its
    georef where the format can (.exr, .tif, .gtif, .asc). What OUT's format cannot
    keep (a georeferenced origin, no-data, precision) is listed on stderr as warnings.
    """
    from terrain.formats import check_writable, format_for
    from terrain.formats import convert as convert_file
    from terrain.geo.readers import is_dem

    geo = {k: v for k, v in dict(crs=crs, source_crs=source_crs, resampling=resampling, fill_voids=fill_voids,
                                   max_fill_distance=max_fill_distance, bbox=bbox, bbox_crs=bbox_crs, size=size,
                                   units=units, exaggeration=exaggeration).items() if v is not None}
    check_writable(dst)  # an unknown or read-only extension is the first thing to hear about
    if geo or len(src) > 1 or is_dem(src[0]):
        _convert_dem(list(src), dst, spacing, fill_nodata, geo)
        return
    src = src[0]
    format_for(src)
    refuse_overlap(with_sidecars(dst) if format_for(dst).name == "r16" else [dst], with_sidecars(src))
    options = {}
    if spacing is not None:
        options["spacing"] = spacing
    if height_range is not None:
        options["height_range"] = height_range
    c = convert_file(src, dst, nodata_fill=fill_nodata, check=_not_lonlat(src) if spacing is None else None,
                     **options)
    for lost in c.losses:
        click.echo(f"warning: {dst}: not kept: {lost}", err=True)
    ny, nx = c.shape
    lo, hi = c.height_range
    click.echo(f"{src} ({c.src_format}) → {dst} ({c.dst_format}): {nx} x {ny} points, {c.spacing:g} m apart, "
               f"heights {lo:.3f} .. {hi:.3f} m; largest change {c.largest_change:.4g} m "
               f"({format_for(dst).quantisation if any(x.startswith('precision') for x in c.losses) else 'exact'})")


def _not_lonlat(path: str):
    """For an .asc or XYZ file without a CRS: refuse a grid that looks like one in degrees (docs/terrain-geo.md:
    a DEM in degrees is never treated as square metres)."""
    if os.path.splitext(path)[1].lower() not in (".asc", ".xyz", ".csv", ".txt"):
        return None

    def check(hf) -> None:
        from terrain.errors import TerrainFormatError
        from terrain.geo.readers import lonlat_problem

        problem = lonlat_problem(path, hf)
        if problem:
            raise TerrainFormatError(path, problem)

    return check


def _convert_dem(src: list[str], dst: str, spacing, fill_nodata, geo: dict) -> None:
    """``farm terrain convert`` for DEMs: read, fill, reproject (terrain.geo), write OUT atomically."""
    from terrain import TerrainParameterError, write_heightfield
    from terrain.formats import format_for
    from terrain.geo import DemSource

    dem = DemSource(path=src[0] if len(src) == 1 else tuple(src), spacing=spacing, **geo)
    refuse_overlap(with_sidecars(dst) if format_for(dst).name == "r16" else [dst], [*dem.inputs(), *with_sidecars(*src)])
    problems = dem.validate()
    if problems:
        name, message = problems[0]
        raise TerrainParameterError(f"--{name.replace('_', '-')}" if name != "path" else "IN", message)
    hf = dem.build()
    georef, ext = hf.metadata["georef"], os.path.splitext(dst)[1].lower()
    if ext not in _KEEP_GEOREF:
        click.echo(f"warning: {dst}: not kept: the georef ({georef.crs}, SW point {georef.offset[0]:.3f}, "
                   f"{georef.offset[1]:.3f}); .exr, .tif, .gtif and .asc keep it", err=True)
    if "filled" in hf.metadata and ext not in _KEEP_FILLED:
        click.echo(f"warning: {dst}: not kept: the mask of filled voids; .exr keeps it", err=True)
    options = {}
    if hf.nodata is not None and not format_for(dst).keeps_nodata:
        if fill_nodata is None:
            raise TerrainParameterError("--fill-nodata", f"{int(hf.nodata.sum()):,} points are left without a height "
                                                         f"and {format_for(dst).name} cannot mark them; give a height")
        options["nodata_fill"] = float(fill_nodata)
    write_heightfield(dst, hf, **options)
    ny, nx = hf.shape
    lo, hi = hf.height_range()
    d = hf.metadata["dem"]
    click.echo(f"{', '.join(src)} → {dst}: {nx} x {ny} points, {hf.spacing:g} m apart in {georef.crs} (SW point "
               f"{georef.offset[0]:.3f}, {georef.offset[1]:.3f}), heights {lo:.3f} .. {hi:.3f} m; "
               f"{d['voids']} voids in the output: {d['filled']} points filled, {d['unfilled']} left without a height")


def _coerce(tp, text: str, name: str):
    origin = typing.get_origin(tp)
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if origin is not None and args and origin is not tuple:
        tp = args[0]
    try:
        if tp is bool:
            return text.lower() in ("1", "true", "yes", "on")
        if tp is int:
            return int(text)
        if tp is float:
            return float(text)
        if typing.get_origin(tp) is tuple:
            return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise click.BadParameter(f"{name}: expected {getattr(tp, '__name__', tp)}, got {text!r}", param_hint="-p") from None
    return text


@command.command("generate")
@click.argument("kind", metavar="KIND", type=click.Choice(SOURCES.names()))
@click.argument("out", type=click.Path(dir_okay=False))
@click.option("-p", "--param", "params", multiple=True, metavar="KEY=VALUE",
              help="A source setting, e.g. -p seed=3 -p size=513 -p height=1500 (see docs/terrain.md).")
@handle_errors
def generate(kind, out, params):
    """Generate a KIND terrain and write it to OUT; KIND is one of the job spec's terrain sources:
    fbm, ridged, diamond_square, or any other in terrain.manifest.SOURCES given its required -p settings."""
    from terrain import write_heightfield
    from terrain.formats import format_for

    format_for(out)
    refuse_overlap(with_sidecars(out), [])
    cls = SOURCES[kind]
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for p in params:
        key, sep, text = p.partition("=")
        if not sep or key not in names:
            raise click.BadParameter(f"expected KEY=VALUE with KEY one of {', '.join(sorted(names))}, got {p!r}", param_hint="-p")
        values[key] = _coerce(hints[key], text, key)
    required = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in values
                and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if required:
        raise click.BadParameter(f"the {kind} source needs {', '.join(f'-p {r}=...' for r in required)}",
                                 param_hint="-p")
    src = cls(**values)
    problems = src.validate()
    if problems:
        raise click.BadParameter("; ".join(f"{k}: {m}" for k, m in problems), param_hint="-p")
    hf = src.build()
    write_heightfield(out, hf)
    lo, hi = hf.height_range()
    click.echo(f"{out}: {kind} {hf.shape[1]} x {hf.shape[0]} points, {hf.spacing:g} m apart, heights {lo:.1f} .. {hi:.1f} m")


@command.command("mill")
@click.argument("src", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("out", metavar="OUT.nc", type=click.Path(dir_okay=False))
@click.option("--stock", callback=_floats(3), default="150,150,40", show_default=True, metavar="X,Y,Z", help="Block size in mm.")
@click.option("-z", "--exaggeration", type=float, default=1.0, show_default=True, help="Vertical exaggeration.")
@click.option("--base", type=float, default=5.0, show_default=True, help="Material under the lowest point, mm.")
@click.option("-r", "--tool-radius", type=float, default=1.5, show_default=True, help="Finishing ball-end radius, mm.")
@click.option("--rough-tool-radius", type=float, default=None, help="Roughing ball-end radius, mm [2 × tool radius].")
@click.option("--stepover", type=float, default=0.5, show_default=True, help="Finishing line spacing, mm.")
@click.option("--rough-stepover", type=float, default=None, help="Roughing line spacing, mm [roughing radius].")
@click.option("--stepdown", type=float, default=3.0, show_default=True, help="Roughing layer depth, mm.")
@click.option("--allowance", type=float, default=0.5, show_default=True, help="Material roughing leaves, mm.")
@click.option("--safe-height", type=float, default=5.0, show_default=True, help="Rapids this far above the stock, mm.")
@click.option("--resolution", type=float, default=0.2, show_default=True, help="Sampling step, mm.")
@click.option("--feed", type=float, default=1200.0, show_default=True, help="Cutting feed, mm/min.")
@click.option("--plunge-feed", type=float, default=300.0, show_default=True, help="Plunge feed, mm/min.")
@click.option("--spindle", type=float, default=18000.0, show_default=True, help="Spindle speed, rpm.")
@click.option("--no-roughing", is_flag=True, help="Finishing pass only.")
@click.option("--nodata", type=click.Choice(["refuse", "fill", "skip"]), default="refuse", show_default=True,
              help="Points without a height: refuse, fill (a smooth surface over each hole) or skip (leave the stock).")
@click.option("--margin", type=float, default=0.0, show_default=True,
              help="Stock top left uncut on every side to set Z0 on, mm [0: Z is set on the spoilboard].")
@click.option("--picture", type=click.Path(dir_okay=False), default=None,
              help="Toolpath picture (PNG) [OUT's name with .toolpath.png, e.g. dem.toolpath.png for dem.nc].")
@click.option("--no-picture", is_flag=True, help="Do not draw the toolpath picture.")
@click.option("--engrave", "engrave", multiple=True, type=click.Path(dir_okay=False), metavar="FEATURES",
              help="Engrave the lines of this GeoJSON/GeoPackage/Shapefile/GPX file after finishing "
                   "(repeatable; IN must be georeferenced).")
@click.option("--engrave-layer", default=None, help="Only this layer of the --engrave files [all].")
@click.option("--engrave-tool", type=click.Choice(["vbit", "ball"]), default="vbit", show_default=True,
              help="Engraving cutter: a V-bit or a ball end.")
@click.option("--engrave-depth", type=float, default=0.3, show_default=True, help="Groove depth below the surface, mm.")
@click.option("--engrave-radius", type=float, default=1.5, show_default=True,
              help="Engraving cutter radius (a V-bit's at the top of its cone), mm.")
@click.option("--engrave-angle", type=float, default=60.0, show_default=True, help="V-bit included angle, degrees.")
@handle_errors
def mill(src, out, stock, exaggeration, base, tool_radius, rough_tool_radius, stepover, rough_stepover, stepdown,
         allowance, safe_height, resolution, feed, plunge_feed, spindle, no_roughing, nodata, margin, picture, no_picture,
         engrave, engrave_layer, engrave_tool, engrave_depth, engrave_radius, engrave_angle):
    """G-code that mills the terrain IN from a block with a ball-end cutter (roughing, then finishing, then
    engraving the --engrave lines)."""
    from terrain import read_heightfield
    from terrain.milling import MillSettings, plan_milling, render_toolpath, write_gcode

    settings = MillSettings(stock=stock, exaggeration=exaggeration, base=base, tool_radius=tool_radius,
                            rough_tool_radius=rough_tool_radius, stepover=stepover, rough_stepover=rough_stepover,
                            stepdown=stepdown, allowance=allowance, safe_height=safe_height, resolution=resolution,
                            feed=feed, plunge_feed=plunge_feed, spindle=spindle, roughing=not no_roughing,
                            nodata=nodata, margin=margin, engrave_tool=engrave_tool, engrave_depth=engrave_depth,
                            engrave_radius=engrave_radius, engrave_angle=engrave_angle)
    problems = settings.validate()
    if problems:
        raise click.BadParameter("; ".join(f"{k.replace('_', '-')}: {m}" for k, m in problems))
    if not no_picture:
        # not OUT's stem + .png: for `mill dem.png dem.nc` that is the input itself
        picture = picture or toolpath_picture_name(out)
    refuse_overlap([out, None if no_picture else picture], [*with_sidecars(src), *engrave])
    hf = read_heightfield(src)
    lines = _engrave_lines(src, hf, engrave, engrave_layer) if engrave else None
    job = plan_milling(hf, settings, engrave=lines)
    for warning in job.warnings:
        click.echo(f"warning: {warning}", err=True)
    write_gcode(out, job)
    st = job.stats()
    mx, my, relief = st["model_mm"]
    click.echo(f"{out}: model {mx:.1f} x {my:.1f} mm, relief {relief:.1f} mm ({st['scale_mm_per_m'] * 1000:.4g} mm/km), "
               f"{st['cuts']} cuts, {st['feed_length_mm'] / 1000:.1f} m of feed, about {st['estimated_minutes']:.0f} min")
    engraved = [p for p in job.passes if p.name == "engraving"]
    if engrave:
        click.echo(f"{out}: engraving {sum(len(p.cuts) for p in engraved)} cuts with a {settings.engrave_tool} "
                   f"{settings.engrave_depth:g} mm deep")
    if not no_picture:
        render_toolpath(job, picture)
        click.echo(f"{picture}: toolpath picture")


def _engrave_lines(src: str, hf, paths, layer):
    """The lines (and polygon rings) of the --engrave files, in the terrain's metres."""
    from terrain.errors import FeatureFileError
    from terrain.geo.vectors import off_terrain, read_features

    georef = hf.metadata.get("georef")
    if georef is None:
        raise click.BadParameter(f"{src} has no georeference (a CRS and a position), so the features' coordinates "
                                 f"cannot be placed on it; engrave on a DEM read with its CRS (a GeoTIFF, .hgt, "
                                 f".asc with .prj: docs/terrain-geo.md)", param_hint="--engrave")
    lines = []
    for path in paths:
        features = read_features(path, georef, layer=layer)
        found = [l.xy for l in features.lines] + [r for p in features.polygons for r in p.xy]
        if not found:
            raise FeatureFileError(path, "no lines or polygons to engrave (points only?); expected a line or polygon")
        off = off_terrain(features, hf.extent, georef)
        if off:  # engraving nothing is not a success
            raise FeatureFileError(path, off.removeprefix(f"{path}: "))
        lines += found
    return lines


def toolpath_picture_name(out: str) -> str:
    """The default toolpath picture beside the G-code ``out``: ``dem.nc`` → ``dem.toolpath.png``."""
    return os.path.splitext(out)[0] + ".toolpath.png"


def _add_subcommands() -> None:
    package = importlib.import_module(__package__)
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if not info.name.startswith("terrain_"):
            continue
        module = importlib.import_module(f"{__package__}.{info.name}")
        sub = getattr(module, "command", None)
        if isinstance(sub, click.Command) and sub.name not in command.commands:
            command.add_command(sub)


_add_subcommands()
