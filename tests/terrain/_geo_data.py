"""Real DEMs for the terrain.geo tests: matplotlib's two sample DEMs written as EPSG:4326 GeoTIFFs.

- ``jacksboro_fault_dem.npz``: ``elevation`` (344 rows × 403 columns, int16 metres), ``dx = dy = 1/1200``°
  (3″), ``xmin``/``xmax`` the western/eastern pixel edges and ``ymin``/``ymax`` the latitudes of the
  FIRST and LAST rows' outer edges: ``ymin`` = 36.7329 is the northern edge (it is the larger number), so
  row 0 is the northern row — the array is already in GeoTIFF order (matplotlib's own examples show it
  with ``imshow``'s default origin="upper", north up). 344 × 1/1200 = ymin − ymax and 403 × 1/1200 =
  xmax − xmin: the bounds are pixel edges.
- ``topobathy.npz``: ``topo`` (91 × 120 float32 metres, negative under the sea), ``longitude`` 234..238
  (degrees east: 126..122°W) and ``latitude`` 48.0..50.0 ascending (row 0 the SOUTH), on a Mercator-like
  grid whose latitude steps shrink northwards; written here on a regular latitude grid (each column
  interpolated linearly in latitude), north first.
"""
from __future__ import annotations

import numpy as np

JACKSBORO_STEP = 1.0 / 1200.0


def _sample(name: str) -> str:
    from matplotlib import cbook

    return cbook.get_sample_data(name, asfileobj=False)


def jacksboro() -> tuple[np.ndarray, object]:
    """(elevation int16 north-first, the GDAL transform)."""
    from rasterio.transform import from_origin

    d = np.load(_sample("jacksboro_fault_dem.npz"))
    z = d["elevation"]
    north, west = float(d["ymin"]), float(d["xmin"])
    assert np.isclose(float(d["ymin"]) - float(d["ymax"]), z.shape[0] * float(d["dy"]))
    assert np.isclose(float(d["xmax"]) - west, z.shape[1] * float(d["dx"]))
    return z, from_origin(west, north, float(d["dx"]), float(d["dy"]))


def topobathy() -> tuple[np.ndarray, object]:
    """(topo float32 north-first on a regular lat grid, the GDAL transform)."""
    from rasterio.transform import from_origin

    d = np.load(_sample("topobathy.npz"))
    lat = d["latitude"].astype(np.float64)
    lon = d["longitude"].astype(np.float64) - 360.0
    topo = d["topo"].astype(np.float64)
    dlon = float(np.mean(np.diff(lon)))
    dlat = (lat[-1] - lat[0]) / (len(lat) - 1)
    regular = lat[0] + dlat * np.arange(len(lat))
    z = np.stack([np.interp(regular, lat, topo[:, i]) for i in range(topo.shape[1])], axis=1)
    return z[::-1].astype(np.float32), from_origin(lon[0] - dlon / 2, regular[-1] + dlat / 2, dlon, dlat)


def write_tif(path, z: np.ndarray, transform, crs: str | None = "EPSG:4326", nodata=None, units: str | None = None) -> str:
    import rasterio

    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype=z.dtype.name,
                       crs=crs, transform=transform, nodata=nodata) as ds:
        ds.write(z, 1)
        if units:
            ds.set_band_unit(1, units)
    return str(path)


def _hills(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    return 450 + 250 * np.sin(lon * 9.0) * np.cos(lat * 7.0) + 120 * np.sin(lon * 23.0 + lat * 17.0)


def srtm_tiles(folder) -> tuple[str, str]:
    """N36W085.hgt and N36W084.hgt (3″, 1201²): smooth synthetic hills, with the real Jacksboro DEM in its place
    in N36W085 (its 3″ cells are the SRTM grid's: row 321, column 704 of the tile is its north-west cell)."""
    import os

    from terrain.geo import write_hgt

    z, t = jacksboro()
    row0, col0 = round((37 - (t.f - JACKSBORO_STEP / 2)) * 1200), round((t.c + JACKSBORO_STEP / 2 + 85) * 1200)
    assert (row0, col0) == (321, 704)
    paths = []
    for west in (-85, -84):
        rows, cols = np.mgrid[0:1201, 0:1201]
        tile = _hills(west + cols / 1200, 37 - rows / 1200).astype(np.int16)
        if west == -85:
            tile[row0:row0 + z.shape[0], col0:col0 + z.shape[1]] = z
        path = os.path.join(str(folder), f"N36W{-west:03d}.hgt")
        write_hgt(path, tile)
        paths.append(path)
    return paths[0], paths[1]
