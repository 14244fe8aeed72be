"""Where a terrain lies on the Earth: its metric CRS and the offset of local (0, 0).

Local terrain coordinates (Heightfield origin and spacing, camera keyframes, the
renderer; docs/conventions.md: +x east, +y north, metres) are the CRS's
coordinates less :attr:`GeoRef.offset`. A DEM terrain has origin (0, 0) at its
south-west grid point, so ``offset`` is that point's easting and northing.

pyproj is imported on first use (``import terrain.geo.georef`` stays cheap: the
terrain EXR reader builds GeoRefs from a header attribute).

Example
-------
>>> g = GeoRef("EPSG:32617", (740000.0, 4040000.0))
>>> g.to_json()
{'crs': 'EPSG:32617', 'offset': [740000.0, 4040000.0]}
>>> GeoRef.from_json(g.to_json()) == g
True
>>> utm_crs_for(-84.25, 36.6), utm_crs_for(151.2, -33.9)
('EPSG:32616', 'EPSG:32756')
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

import numpy as np

from ..errors import TerrainParameterError

__all__ = ["GeoRef", "lonlat_to_local", "local_to_lonlat", "utm_crs_for", "parse_crs", "LONLAT"]

#: The CRS of longitudes and latitudes (WGS 84, x = longitude, y = latitude with always_xy).
LONLAT = "EPSG:4326"


@dataclass(frozen=True)
class GeoRef:
    """A terrain's metric CRS (``crs``: any string pyproj accepts) and the CRS coordinates of local (0, 0)."""

    crs: str
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.crs, str) or not self.crs.strip():
            raise TerrainParameterError("georef.crs", f"expected a CRS string such as 'EPSG:32617', got {self.crs!r}")
        try:
            e, n = (float(v) for v in self.offset)
        except (TypeError, ValueError):
            raise TerrainParameterError("georef.offset", f"expected [easting, northing], got {self.offset!r}") from None
        if not (math.isfinite(e) and math.isfinite(n)):
            raise TerrainParameterError("georef.offset", f"expected finite numbers, got {self.offset!r}")
        object.__setattr__(self, "offset", (e, n))

    def to_json(self) -> dict:
        return {"crs": self.crs, "offset": [self.offset[0], self.offset[1]]}

    @classmethod
    def from_json(cls, data: dict | str) -> "GeoRef":
        """A GeoRef from :meth:`to_json`'s dict (or its JSON text)."""
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except ValueError as exc:
                raise TerrainParameterError("georef", f"not JSON ({exc})") from None
        if not isinstance(data, dict) or "crs" not in data or "offset" not in data:
            raise TerrainParameterError("georef", f"expected {{'crs': ..., 'offset': [e, n]}}, got {data!r}")
        offset = data["offset"]
        if not isinstance(offset, (list, tuple)) or len(offset) != 2:
            raise TerrainParameterError("georef.offset", f"expected [easting, northing], got {offset!r}")
        return cls(data["crs"], tuple(offset))

    def to_local(self, lon, lat):
        return lonlat_to_local(self, lon, lat)

    def to_lonlat(self, x, y):
        return local_to_lonlat(self, x, y)


def parse_crs(text: str, what: str = "crs"):
    """``text`` as a pyproj CRS, or a TerrainParameterError naming ``what`` and what was expected."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(text)
    except (CRSError, TypeError, ValueError) as exc:
        raise TerrainParameterError(what, f"not a coordinate reference system pyproj knows: {text!r} "
                                          f"(expected e.g. 'EPSG:32617' or a PROJ string; {exc})") from None


@functools.lru_cache(maxsize=32)
def _transformer(src: str, dst: str):
    from pyproj import Transformer
    from pyproj.exceptions import ProjError

    try:
        return Transformer.from_crs(parse_crs(src), parse_crs(dst), always_xy=True)
    except ProjError as exc:  # e.g. a local (engineering) CRS, which no operation ties to the Earth
        raise TerrainParameterError("crs", f"no transformation from {_short(src)} to {_short(dst)} ({exc}); both "
                                           "must be geographic or projected CRSs on the Earth") from None


def _short(text: str) -> str:
    return text if len(text) <= 80 else text[:77] + "..."


def lonlat_to_local(georef: GeoRef, lon, lat) -> tuple[np.ndarray, np.ndarray]:
    """Local terrain (x, y) metres of longitudes/latitudes in degrees (scalars or arrays).

    Example
    -------
    >>> g = GeoRef("EPSG:32631", (500000.0, 0.0))
    >>> [round(float(v), 3) for v in lonlat_to_local(g, 3.0, 0.0)]
    [0.0, 0.0]
    """
    e, n = _transformer(LONLAT, georef.crs).transform(np.asarray(lon, np.float64), np.asarray(lat, np.float64))
    return np.asarray(e) - georef.offset[0], np.asarray(n) - georef.offset[1]


def local_to_lonlat(georef: GeoRef, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes and latitudes (degrees) of local terrain (x, y) metres."""
    e = np.asarray(x, np.float64) + georef.offset[0]
    n = np.asarray(y, np.float64) + georef.offset[1]
    lon, lat = _transformer(georef.crs, LONLAT).transform(e, n)
    return np.asarray(lon), np.asarray(lat)


def utm_crs_for(lon: float, lat: float) -> str:
    """The WGS 84 UTM zone holding (lon, lat), as ``EPSG:326zz`` (north) or ``EPSG:327zz`` (south).

    Plain 6° zones from 180°W, with the Norway (32V) and Svalbard (31X–37X) exceptions.
    """
    lon, lat = float(lon), float(lat)
    if not (math.isfinite(lon) and math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise TerrainParameterError("lonlat", f"expected a longitude and a latitude in degrees, got ({lon}, {lat})")
    lon = (lon + 180.0) % 360.0 - 180.0
    zone = min(int((lon + 180.0) // 6.0) + 1, 60)
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    elif 72.0 <= lat < 84.0 and 0.0 <= lon < 42.0:
        zone = 31 if lon < 9.0 else 33 if lon < 21.0 else 35 if lon < 33.0 else 37
    return f"EPSG:{32600 + zone if lat >= 0 else 32700 + zone}"
