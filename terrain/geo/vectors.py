"""Vector features (roads, rivers, tracks, boundaries, lakes, labelled points) read onto a terrain.

:func:`read_features` reads GeoJSON, GeoPackage, Shapefile and GPX with pyogrio,
turns the geometries into shapely objects, reprojects their coordinates from the
file's CRS to the terrain's metric CRS with pyproj (``always_xy``: x east, y
north) and subtracts the terrain's ``GeoRef.offset``, so every coordinate is in
the local metres of docs/conventions.md (the ones Heightfield origin/spacing,
keyframes and the renderer use).

Multi-geometries are split into their parts (a MultiLineString of three rivers
is three :class:`Line` s with the same properties); a polygon keeps its holes.
A file without a CRS is refused unless its format fixes one (GeoJSON, RFC 7946,
and GPX are longitude/latitude on WGS 84).

Example
-------
>>> import json, os, tempfile
>>> from types import SimpleNamespace
>>> p = os.path.join(tempfile.mkdtemp(), "road.geojson")
>>> _ = open(p, "w").write(json.dumps({"type": "FeatureCollection", "features": [{"type": "Feature",
...     "properties": {"kind": "road"}, "geometry": {"type": "LineString", "coordinates": [[-81, 0], [-81, 0.001]]}}]}))
>>> f = read_features(p, SimpleNamespace(crs="EPSG:32617", offset=(500000.0, 0.0)))
>>> len(f.lines), f.lines[0].properties, np.round(f.lines[0].xy, 1).tolist()
(1, {'kind': 'road'}, [[0.0, 0.0], [0.0, 110.5]])
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import FeatureFileError

__all__ = ["Line", "Polygon", "Point", "Features", "read_features", "check_feature_file", "FEATURE_FORMATS",
           "off_terrain", "file_off_terrain"]

#: extension → (GDAL/OGR driver, the format's name in messages, the CRS its standard fixes or None)
FEATURE_FORMATS: dict[str, tuple[str, str, str | None]] = {
    ".geojson": ("GeoJSON", "GeoJSON", "OGC:CRS84"),
    ".json": ("GeoJSON", "GeoJSON", "OGC:CRS84"),
    ".gpkg": ("GPKG", "GeoPackage", None),
    ".shp": ("ESRI Shapefile", "Shapefile", None),
    ".gpx": ("GPX", "GPX", "OGC:CRS84"),
}


class _GeoRefLike(Protocol):  # terrain.geo.GeoRef; anything with its two fields serves
    crs: str
    offset: tuple[float, float]


@dataclass(frozen=True, eq=False)
class Line:
    """A polyline: ``xy`` (N ≥ 2, 2) float64 local metres, and its feature's properties."""

    xy: np.ndarray
    properties: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Polygon:
    """A polygon: ``xy`` is its rings, the exterior first then the holes, each (N, 2) float64 local
    metres and closed (the last point repeats the first)."""

    xy: tuple[np.ndarray, ...]
    properties: dict = field(default_factory=dict)

    @property
    def exterior(self) -> np.ndarray:
        return self.xy[0]

    @property
    def holes(self) -> tuple[np.ndarray, ...]:
        return self.xy[1:]


@dataclass(frozen=True, eq=False)
class Point:
    """A point: ``xy`` (1, 2) float64 local metres, and its feature's properties (labels come from them)."""

    xy: np.ndarray
    properties: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Features:
    """What :func:`read_features` found, split by kind; ``source`` names the file."""

    lines: tuple[Line, ...] = ()
    polygons: tuple[Polygon, ...] = ()
    points: tuple[Point, ...] = ()
    source: str = ""

    def __len__(self) -> int:
        return len(self.lines) + len(self.polygons) + len(self.points)

    def __add__(self, other: "Features") -> "Features":
        return Features(self.lines + other.lines, self.polygons + other.polygons, self.points + other.points,
                        self.source or other.source)

    def bounds(self) -> tuple[float, float, float, float] | None:
        """(xmin, ymin, xmax, ymax) of every coordinate, or None when there are none."""
        arrays = [l.xy for l in self.lines] + [r for p in self.polygons for r in p.xy] + [p.xy for p in self.points]
        if not arrays:
            return None
        a = np.concatenate(arrays)
        return (float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 0].max()), float(a[:, 1].max()))


def _format(path: str) -> tuple[str, str, str | None]:
    ext = os.path.splitext(path)[1].lower()
    if ext not in FEATURE_FORMATS:
        raise FeatureFileError(path, f"unknown feature file extension {ext or '(none)'!r}; expected one of "
                                     f"{', '.join(sorted(FEATURE_FORMATS))} (GeoJSON, GeoPackage, Shapefile, GPX)")
    return FEATURE_FORMATS[ext]


def _layers(path: str, driver: str, kind: str, layer: str | None) -> list[str]:
    """The layers to read (all the file's layers when ``layer`` is None), after checking the file is what its
    extension says."""
    import pyogrio
    from pyogrio.errors import CRSError, DataLayerError, DataSourceError

    try:
        if driver == "GeoJSON":  # one layer; listing it would parse the whole file once more
            info = pyogrio.read_info(path)
            names, found = [str(info["layer_name"])], info["driver"]
        else:
            names = [str(n) for n, _ in pyogrio.list_layers(path)]
            found = pyogrio.read_info(path, layer=names[0])["driver"] if names else None
    except CRSError as exc:
        raise _unreadable_crs(path, kind, exc) from None
    except (DataSourceError, DataLayerError):
        raise FeatureFileError(path, f"not a {kind} file (GDAL cannot open it as one); expected {kind} as its "
                                     f"extension says") from None
    if found != driver:
        raise FeatureFileError(path, f"not a {kind} file: it reads as {found or 'nothing GDAL knows'}; expected {kind} "
                                     f"as its extension says")
    if layer is None:
        if driver == "GPX":  # route_points and track_points repeat the routes' and tracks' vertices as points
            return [n for n in names if n not in ("route_points", "track_points")]
        return names
    if layer not in names:
        raise FeatureFileError(path, f"no layer {layer!r}; the file's layers: {', '.join(names) or '(none)'}")
    return [layer]


def _unreadable_crs(path: str, kind: str, exc: Exception) -> FeatureFileError:
    """GDAL found a CRS in the file (a Shapefile's .prj) but cannot parse it."""
    what = "its .prj names" if kind == "Shapefile" else "it names"
    return FeatureFileError(path, f"{what} a CRS GDAL cannot read ({str(exc).strip()[:160]}); expected a complete "
                                  "CRS (WKT as GIS programs write it, or EPSG:…) so its coordinates can be placed")


def _declared_crs(path: str, kind: str) -> str | None:
    """A CRS the file declares beside what GDAL reports, or None: a Shapefile's .prj text, a GeoJSON
    ``crs`` member's name near the top of the file. GDAL passes over one it cannot parse (no CRS for
    the .prj, WGS 84 for the GeoJSON); checked here, such a file is refused instead of misplaced."""
    import re

    if kind == "Shapefile":
        prj = os.path.splitext(path)[0] + ".prj"
        if os.path.isfile(prj):
            with open(prj, encoding="utf-8", errors="replace") as fh:
                return fh.read(1_000_000).strip() or None
        return None
    if kind == "GeoJSON":
        with open(path, "rb") as fh:
            head = fh.read(1 << 20).decode("utf-8", errors="replace")
        m = re.search(r'"crs"\s*:\s*\{.{0,200}?"name"\s*:\s*"([^"]{1,500})"', head, re.S)
        return m.group(1) if m else None
    return None


def _source_crs(path: str, file_crs: str | None, implied: str | None, kind: str):
    """The pyproj CRS of the file's coordinates (its own, or the one its format implies)."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    declared = _declared_crs(path, kind)
    if declared is not None:
        try:
            src = CRS.from_user_input(declared)
        except CRSError as exc:
            what = "its .prj" if kind == "Shapefile" else "its crs member"
            raise FeatureFileError(path, f"{what} names an unknown CRS {declared[:80]!r} ({str(exc)[:120]}); "
                                         f"expected a CRS pyproj knows (EPSG:…, WKT, a PROJ string)") from None
        if not file_crs:
            file_crs = src.to_wkt()
    if not file_crs:
        if implied is None:
            hint = " (a .shp needs its .prj beside it)" if kind == "Shapefile" else ""
            raise FeatureFileError(path, f"the {kind} file has no CRS{hint}; expected one to say where its "
                                         f"coordinates are (its standard does not imply one)")
        file_crs = implied
    try:
        src = CRS.from_user_input(file_crs)
    except CRSError as exc:
        raise FeatureFileError(path, f"unknown CRS {str(file_crs)[:80]!r}: {exc}; expected one pyproj knows") from None
    if not (src.is_geographic or src.is_projected):
        raise FeatureFileError(path, f"the CRS {src.name!r} is not tied to the Earth (a local engineering CRS); "
                                     f"expected a geographic or projected CRS")
    return src


def _transformer(path: str, file_crs: str | None, implied: str | None, kind: str, georef: _GeoRefLike):
    from pyproj import CRS, Transformer
    from pyproj.exceptions import CRSError, ProjError

    src = _source_crs(path, file_crs, implied, kind)
    try:
        dst = CRS.from_user_input(georef.crs)
    except CRSError as exc:
        raise FeatureFileError(path, f"the terrain's CRS {georef.crs!r} is unknown: {exc}") from None
    try:
        return Transformer.from_crs(src, dst, always_xy=True)
    except ProjError as exc:
        raise FeatureFileError(path, f"its CRS {src.name!r} cannot be taken to the terrain's {georef.crs} ({exc}); "
                                     "expected a CRS PROJ can transform") from None


def check_feature_file(path: str | os.PathLike, *, layer: str | None = None) -> None:
    """Raise :class:`~terrain.errors.FeatureFileError` if :func:`read_features` would refuse the file for
    its format, its layers or its CRS; reads headers only (no geometry), for a spec's validation."""
    import pyogrio
    from pyogrio.errors import CRSError, DataLayerError, DataSourceError

    path = os.fspath(path)
    driver, kind, implied = _format(path)
    if not os.path.isfile(path):
        raise FeatureFileError(path, f"no such file; expected a {kind} file")
    for name in _layers(path, driver, kind, layer):
        try:
            info = pyogrio.read_info(path, layer=name)
        except CRSError as exc:
            raise _unreadable_crs(path, kind, exc) from None
        except (DataSourceError, DataLayerError) as exc:
            raise FeatureFileError(path, f"layer {name!r} cannot be read: {exc}") from None
        if info.get("features", 1):
            _source_crs(path, info.get("crs"), implied, kind)


def _properties(fields, field_data, k: int) -> dict:
    out: dict[str, Any] = {}
    for name, column in zip(fields, field_data):
        v = column[k]
        if isinstance(v, np.generic):
            v = v.item()
        if v is None or isinstance(v, float) and math.isnan(v):
            continue  # null: a field of the file's schema this feature does not have
        out[str(name)] = v
    return out


def _parts(geom, where: str, path: str):
    """Yield ("line" | "polygon" | "point", shapely part) for every simple part of ``geom``."""
    import shapely

    if geom is None or geom.is_empty:
        raise FeatureFileError(path, f"{where} has an empty geometry; expected a point, line or polygon")
    kind = shapely.get_type_id(geom)
    if kind in (4, 5, 6, 7):  # Multi*, GeometryCollection
        for part in geom.geoms:
            yield from _parts(part, where, path)
    elif kind == 0:
        yield "point", geom
    elif kind in (1, 2):  # LineString, LinearRing
        yield "line", geom
    elif kind == 3:
        yield "polygon", geom
    else:
        raise FeatureFileError(path, f"{where} has an unsupported geometry {geom.geom_type}; expected a point, "
                                     "line or polygon")


def _decode(wkb, path: str, layer: str):
    """Shapely geometries of the layer's WKB; one GEOS refuses (a line of one point) is named."""
    import shapely
    from shapely.errors import GEOSException

    try:
        return shapely.from_wkb(wkb)
    except GEOSException:
        for k, item in enumerate(wkb):
            try:
                shapely.from_wkb(item)
            except GEOSException as exc:
                raise FeatureFileError(path, f"layer {layer!r} feature {k} has an invalid geometry ({str(exc).strip()}); "
                                             f"expected a point, a line of at least two points or a polygon") from None
        raise


def read_features(path: str | os.PathLike, georef: _GeoRefLike, *, layer: str | None = None) -> Features:
    """The file's features in the terrain's local metres (see the module text).

    ``georef`` is the terrain's :class:`terrain.geo.GeoRef` (its ``crs`` and ``offset``). ``layer``
    picks one layer (GPX: ``waypoints``, ``routes``, ``tracks``, ``route_points``, ``track_points``); by
    default every layer is read (of a GPX file: waypoints, routes and tracks, not their points again).
    Raises :class:`~terrain.errors.FeatureFileError` naming the file: an unknown extension, a file
    that is not what its extension says, no or an unknown CRS, an empty or unsupported geometry,
    coordinates that do not project.
    """
    import pyogrio.raw
    import shapely
    from pyogrio.errors import CRSError, DataLayerError, DataSourceError

    path = os.fspath(path)
    driver, kind, implied = _format(path)
    if not os.path.isfile(path):
        raise FeatureFileError(path, f"no such file; expected a {kind} file")
    ox, oy = (float(v) for v in georef.offset)
    lines: list[Line] = []
    polygons: list[Polygon] = []
    points: list[Point] = []
    for name in _layers(path, driver, kind, layer):
        try:
            meta, _, wkb, field_data = pyogrio.raw.read(path, layer=name, force_2d=True, datetime_as_string=True)
        except CRSError as exc:
            raise _unreadable_crs(path, kind, exc) from None
        except (DataSourceError, DataLayerError) as exc:
            raise FeatureFileError(path, f"layer {name!r} cannot be read: {exc}") from None
        if wkb is None or len(wkb) == 0:
            continue
        transformer = _transformer(path, meta.get("crs"), implied, kind, georef)
        geoms = _decode(wkb, path, name)
        # one transform for the whole layer (pyproj's per-call cost dominates feature by feature)
        coords, owner = shapely.get_coordinates(geoms, return_index=True)
        x, y = transformer.transform(coords[:, 0], coords[:, 1])
        local = np.column_stack([np.asarray(x, np.float64) - ox, np.asarray(y, np.float64) - oy])
        bad = ~np.isfinite(local).all(axis=1)
        if bad.any():
            raise FeatureFileError(path, f"layer {name!r} feature {int(owner[bad][0])} has coordinates that do not "
                                         f"project to {georef.crs} (outside the CRS's area or not numbers); expected "
                                         f"coordinates in {meta.get('crs') or implied}")
        geoms = shapely.set_coordinates(geoms.copy(), local)
        for k, geom in enumerate(geoms):
            where = f"layer {name!r} feature {k}"
            props = _properties(meta["fields"], field_data, k)
            for part_kind, part in _parts(geom, where, path):
                if part_kind == "point":
                    points.append(Point(shapely.get_coordinates(part), props))
                elif part_kind == "line":
                    xy = shapely.get_coordinates(part)
                    if len(xy) < 2:
                        raise FeatureFileError(path, f"{where} is a line of one point; expected at least two")
                    lines.append(Line(xy, props))
                else:
                    rings = [part.exterior, *part.interiors]
                    polygons.append(Polygon(tuple(shapely.get_coordinates(r) for r in rings), props))
    return Features(tuple(lines), tuple(polygons), tuple(points), path)


def _arrays(features: Features) -> list[np.ndarray]:
    return [l.xy for l in features.lines] + [p.xy[0] for p in features.polygons] + [p.xy for p in features.points]


def _touches(a: np.ndarray, extent) -> bool:
    x0, y0, x1, y1 = extent
    return bool(a[:, 0].max() >= x0 and a[:, 0].min() <= x1 and a[:, 1].max() >= y0 and a[:, 1].min() <= y1)


def _box_text(box, georef, xy: np.ndarray | None = None) -> str:
    """A local box in metres and, with a georef, the longitudes and latitudes of ``xy`` (the box's corners
    by default)."""
    x0, y0, x1, y1 = box
    text = f"x {x0:.0f}..{x1:.0f} m, y {y0:.0f}..{y1:.0f} m"
    if georef is None:
        return text
    from .georef import local_to_lonlat

    if xy is None:
        xy = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    with np.errstate(all="ignore"):
        lon, lat = local_to_lonlat(georef, xy[:, 0], xy[:, 1])
    if np.isfinite(lon).all() and np.isfinite(lat).all():
        text += f" (longitude {lon.min():.4f}..{lon.max():.4f}, latitude {lat.min():.4f}..{lat.max():.4f})"
    return text


def off_terrain(features: Features, extent: tuple[float, float, float, float], georef=None) -> str | None:
    """Why none of ``features`` lies on a terrain whose ``extent`` is (x0, y0, x1, y1) local metres — a message
    naming the file and both extents, suggesting swapped longitude/latitude when swapping them would put the
    features on it — or None when at least one feature touches it (or there are none)."""
    arrays = _arrays(features)
    box = features.bounds()
    if box is None:
        return None
    if _touches(np.array([[box[0], box[1]], [box[2], box[3]]]), extent):
        if any(_touches(a, extent) for a in arrays):  # the first few usually; a feature's box counts as touching
            return None
    where = features.source or "the feature file"
    xy = np.concatenate(arrays)
    message = (f"{where}: none of its features lies on the terrain: they span {_box_text(box, georef, xy)}, the "
               f"terrain {_box_text(extent, georef)}; expected coordinates on the terrain (is the file's CRS right?)")
    if georef is not None:
        from .georef import local_to_lonlat, lonlat_to_local

        with np.errstate(all="ignore"):
            lon, lat = local_to_lonlat(georef, xy[:, 0], xy[:, 1])
            sx, sy = lonlat_to_local(georef, lat, lon) if (np.abs(lon) <= 90).all() else (None, None)
        if sx is not None and np.isfinite(sx).all() and np.isfinite(sy).all() \
                and _touches(np.column_stack([sx, sy]), extent):
            message += ("; with longitude and latitude swapped they would lie on it: the file gives them as "
                        "[latitude, longitude], where GeoJSON (RFC 7946) wants [longitude, latitude]")
    return message


def file_off_terrain(path: str | os.PathLike, georef: _GeoRefLike, extent: tuple[float, float, float, float], *,
                     layer: str | None = None) -> str | None:
    """:func:`off_terrain` from the file's header alone — each layer's bounding box (GDAL's total bounds),
    its outline reprojected to the terrain — for a spec's validation; None when a box touches the terrain or
    the file cannot say (its own problems are :func:`check_feature_file`'s to name)."""
    import pyogrio
    from pyogrio.errors import CRSError, DataLayerError, DataSourceError
    from pyproj.exceptions import ProjError

    path = os.fspath(path)
    k = np.linspace(0.0, 1.0, 17)
    outlines = []
    try:
        driver, kind, implied = _format(path)
        for name in _layers(path, driver, kind, layer):
            info = pyogrio.read_info(path, layer=name, force_total_bounds=True)
            box = info.get("total_bounds")
            if not info.get("features", 1) or box is None or not np.isfinite(box).all():
                continue
            w, s, e, n = (float(v) for v in box)
            x = np.concatenate([w + (e - w) * k, e + 0 * k, e - (e - w) * k, w + 0 * k])
            y = np.concatenate([s + 0 * k, s + (n - s) * k, n + 0 * k, n - (n - s) * k])
            tx, ty = _transformer(path, info.get("crs"), implied, kind, georef).transform(x, y)
            ring = np.column_stack([np.asarray(tx) - georef.offset[0], np.asarray(ty) - georef.offset[1]])
            if not np.isfinite(ring).all():
                return None  # the reader names coordinates that do not project
            outlines.append(Line(ring))
    except (FeatureFileError, CRSError, DataLayerError, DataSourceError, ProjError):
        return None
    return off_terrain(Features(lines=tuple(outlines), source=path), extent, georef) if outlines else None
