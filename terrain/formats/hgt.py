"""SRTM ``.hgt`` tiles as heightfields: read through terrain.geo, reprojected to metres.

An SRTM tile is int16 metres on a grid of whole arc-seconds in longitude and
latitude (its name gives the south-west corner: N36W085.hgt), so, like a
GeoTIFF in lon/lat, it is read with :func:`terrain.geo.read_dem`: reprojected to
the UTM zone of its centre, never taken as square metres. The heightfield's
origin is (0, 0) and ``metadata["georef"]`` says where that lies; voids
(−32768) are left as no-data, as a GeoTIFF's are (the ``dem`` source of a job
fills them). Writing ``.hgt`` is refused: a terrain in metres is not on that grid.
"""
from __future__ import annotations

import os

from ..errors import TerrainFormatError
from ..heightfield import Heightfield

__all__ = ["read_hgt_dem", "write_hgt_refused", "probe_hgt"]


def read_hgt_dem(path: str | os.PathLike) -> Heightfield:
    from ..geo.dem import read_dem

    path = os.fspath(path)
    hf = read_dem(path, fill_voids=False)
    return Heightfield(hf.heights, hf.spacing, hf.origin, hf.nodata, {**hf.metadata, "format": "hgt"})


def write_hgt_refused(path: str | os.PathLike, hf: Heightfield | None = None, **_options) -> None:
    raise TerrainFormatError(os.fspath(path), "cannot write .hgt: an SRTM tile is int16 on a grid of arc-seconds "
                                              "named by its corner, not a terrain in metres; write .exr, .gtif or .asc "
                                              "(they keep the georef)")


def probe_hgt(path: str | os.PathLike) -> None:
    """The tile's name and size, as the reader checks them."""
    from ..geo.readers import read_hgt

    read_hgt(os.fspath(path), header=True)
