"""The job spec's real-DEM terrain source: ``terrain: {dem: {path: N36W085.hgt, crs: auto, …}}``.

The DEM is read in its own CRS, its voids filled, reprojected to a metric CRS
(by default the UTM zone of its centre), cropped and resampled
(:func:`terrain.geo.dem.load_dem`). The heightfield's origin (0, 0) is its
south-west grid point and ``metadata["georef"]`` says where that is, so camera
keyframes in lon/lat (``camera: {geo: true}``) land on the right place.
:meth:`DemSource.georef` reads only the files' headers: the planner converts
keyframes without building the terrain.

Example
-------
>>> src = DemSource(path="N36W085.hgt", bbox=(-84.4, 36.4, -84.1, 36.7), exaggeration=1.5)  # doctest: +SKIP
>>> src.georef()                                                                          # doctest: +SKIP
GeoRef(crs='EPSG:32616', offset=(737340.0, 4032400.0))
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import ClassVar, Literal

__all__ = ["DemSource", "RESAMPLING"]

#: Resampling names (rasterio.enums.Resampling members).
RESAMPLING = ("bilinear", "cubic", "cubic_spline", "lanczos", "nearest", "average")
_UNITS = ("auto", "m", "ft", "us-ft")


@dataclass(frozen=True)
class DemSource:
    """A real survey DEM (GeoTIFF in any CRS, SRTM .hgt, .asc with .prj, XYZ/CSV), reprojected to metres."""

    per_frame: ClassVar[bool] = False
    path: str | tuple[str, ...] = field(metadata={"path": True, "doc": (
        "The DEM file, or a list of tiles to mosaic (same CRS and cell size): .tif/.tiff/.gtif (GeoTIFF, any "
        "CRS), .hgt (SRTM, placed by its name), .asc (its .prj gives the CRS), .xyz/.csv (give source_crs).")})
    crs: str = field(default="auto", metadata={"doc": (
        "The terrain's metric CRS: auto (the file's own when it is projected in metres, else the UTM zone of "
        "the centre), utm (always the UTM zone of the centre), or any CRS pyproj reads: EPSG:32617, a PROJ string.")})
    source_crs: str | None = field(default=None, metadata={"doc": (
        "The CRS of a file that records none (XYZ, .asc without .prj; EPSG:4326 for lon/lat), or one that "
        "overrides the file's.")})
    spacing: float | None = field(default=None, metadata={"doc": (
        "Grid spacing in metres; default: the source's finest cell size at its centre, so no detail is lost.")})
    size: int | None = field(default=None, metadata={"doc": (
        "Resample to this many grid points along x (east); rows follow with square cells. Overrides spacing.")})
    resampling: Literal["bilinear", "cubic", "cubic_spline", "lanczos", "nearest", "average"] = field(
        default="bilinear", metadata={"doc": "How heights are resampled when reprojecting (rasterio's warp)."})
    fill_voids: bool = field(default=True, metadata={"doc": (
        "Fill voids (−32768, the file's nodata, NaN) by inverse-distance interpolation from their edges "
        "(gdal_fillnodata); the filled points are kept as a mask (metadata['filled']).")})
    max_fill_distance: float = field(default=100.0, metadata={"doc": (
        "Fill voids at most this many source cells from data; points farther stay no-data.")})
    nodata: float | None = field(default=None, metadata={"doc": "A further height value that marks voids."})
    units: Literal["auto", "m", "ft", "us-ft"] = field(default="auto", metadata={"doc": (
        "Vertical units of the heights: auto (the file's vertical unit, else metres), m, ft or us-ft; "
        "feet are converted to metres.")})
    exaggeration: float = field(default=1.0, metadata={"doc": "Vertical exaggeration: heights are multiplied by it."})
    bbox: tuple[float, float, float, float] | None = field(default=None, metadata={"doc": (
        "Crop to [west, south, east, north] in bbox_crs (longitudes and latitudes by default).")})
    bbox_crs: str = field(default="EPSG:4326", metadata={"doc": (
        "The CRS of bbox: EPSG:4326 (lon/lat), target (metres in the terrain's CRS), or any CRS pyproj reads.")})

    @property
    def paths(self) -> tuple[str, ...]:
        return (self.path,) if isinstance(self.path, str) else tuple(self.path)

    def validate(self) -> list[tuple[str, str]]:
        """Problems with the settings and, cheaply, the files (headers, CRSs, the bbox against the data)."""
        from ..errors import TerrainError, TerrainParameterError

        out = self.settings_problems()
        if out or not all(os.path.isfile(p) for p in self.paths):
            missing = [p for p in self.paths if p and not os.path.isfile(p)]
            return out + [("path", f"no such file: {p}") for p in missing]
        try:  # the headers, the CRSs and the grid: what the planner and the build will need
            self.georef()
        except TerrainParameterError as exc:
            out.append((exc.name, exc.message))
        except TerrainError as exc:
            field_name = "bbox" if getattr(exc, "message", "").startswith("bbox") else "path"
            out.append((field_name, str(exc)))
        return out

    def settings_problems(self) -> list[tuple[str, str]]:
        """Problems with the settings alone (no file is read)."""
        from ..errors import TerrainError
        from .dem import _horizontal, _is_metric
        from .georef import parse_crs

        out: list[tuple[str, str]] = []
        if not self.paths or not all(self.paths):
            out.append(("path", "a DEM file (or a list of tiles) is required"))
        for name in ("crs", "source_crs", "bbox_crs"):
            value = getattr(self, name)
            if value is None or value in ("auto", "utm", "target"):
                continue
            try:
                crs = parse_crs(value, name)
            except TerrainError as exc:
                out.append((name, exc.message))
                continue
            if name != "crs" and not (_horizontal(crs).is_geographic or _horizontal(crs).is_projected):
                out.append((name, f"{value!r} is not tied to the Earth (neither geographic nor projected); "
                                  "expected e.g. EPSG:4326 or EPSG:32617"))
            if name == "crs" and not _is_metric(crs):
                out.append(("crs", f"{value!r} is not a projected CRS in metres; the terrain needs one (auto, utm, "
                                   "or e.g. EPSG:32617)"))
        if self.spacing is not None and not (self.spacing > 0 and math.isfinite(self.spacing)):
            out.append(("spacing", f"must be a positive number of metres, got {self.spacing}"))
        if self.size is not None and not 2 <= self.size <= 65536:
            out.append(("size", f"expected 2..65536 grid points, got {self.size}"))
        if not self.max_fill_distance > 0:
            out.append(("max_fill_distance", f"must be a positive number of cells, got {self.max_fill_distance}"))
        if not (self.exaggeration > 0 and math.isfinite(self.exaggeration)):
            out.append(("exaggeration", f"must be a positive factor, got {self.exaggeration}"))
        if self.resampling not in RESAMPLING:
            out.append(("resampling", f"expected one of {', '.join(RESAMPLING)}, got {self.resampling!r}"))
        if self.units not in _UNITS:
            out.append(("units", f"expected one of {', '.join(_UNITS)}, got {self.units!r}"))
        if self.bbox is not None and (len(self.bbox) != 4 or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                                                     for v in self.bbox)):
            out.append(("bbox", f"expected [west, south, east, north] (four numbers), got {self.bbox!r}"))
        elif self.bbox is not None:
            w, s, e, n = self.bbox
            if not (w < e and s < n):
                out.append(("bbox", f"expected [west, south, east, north] with west < east and south < north, "
                                    f"got {list(self.bbox)}"))
        return out

    def inputs(self) -> tuple[str, ...]:
        """The files the build reads (each tile, and the .prj beside an .asc or .xyz)."""
        from ..formats.asc import prj_path

        out = []
        for p in self.paths:
            out.append(p)
            prj = prj_path(p)
            if os.path.splitext(p)[1].lower() in (".asc", ".xyz", ".csv", ".txt") and os.path.exists(prj):
                out.append(prj)
        return tuple(out)

    def grid(self):
        """The output grid (:class:`terrain.geo.dem.Grid`) from the files' headers."""
        from .dem import plan_grid, read_headers

        return plan_grid(read_headers(self), self)

    def georef(self):
        """Where the terrain lies (:class:`~terrain.geo.georef.GeoRef`), from the files' headers only."""
        return self.grid().georef

    def spacing_hint(self) -> float | None:
        from ..errors import TerrainError

        try:
            return self.grid().spacing
        except (TerrainError, OSError):
            return None

    def build(self, mu: float | None = None):
        from .dem import load_dem

        return load_dem(self)
