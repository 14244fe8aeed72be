"""Write the example's real-place data from matplotlib's sample DEM (run once; its outputs are committed).

- ``jacksboro.tif``: matplotlib's ``jacksboro_fault_dem.npz`` (USGS 3″ DEM near Jacksboro, Tennessee, around
  36.6°N 84.2°W) as a lon/lat GeoTIFF (EPSG:4326), exactly as downloaded DEMs come.
- ``jacksboro_features.geojson``: the main stream of the DEM's drainage (D8 flow accumulation, traced from its
  outlet upstream), an illustrative road (the least-cost route over gentle ground between two points), and the highest point with a label. The features are
  derived for the example, not surveyed.

    python examples/data/make_jacksboro.py
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np


def load_dem():
    import matplotlib.cbook as cbook

    d = np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    z = d["elevation"].astype(np.int16)
    # the file's "ymin" is the northern edge: row 0 lies at 36.733°N (its y order runs north to south)
    west, north, dx, dy = float(d["xmin"]), float(d["ymin"]), float(d["dx"]), float(d["dy"])
    return z, west, north, dx, dy


def priority_flood(z: np.ndarray) -> np.ndarray:
    """Pits filled (Barnes et al. 2014's priority flood, with a tiny gradient so every cell drains to the edge)."""
    import heapq

    ny, nx = z.shape
    h = z.astype(np.float64).copy()
    done = np.zeros((ny, nx), bool)
    heap = []
    for r in range(ny):
        for c in range(nx):
            if r in (0, ny - 1) or c in (0, nx - 1):
                heapq.heappush(heap, (h[r, c], r, c))
                done[r, c] = True
    while heap:
        v, r, c = heapq.heappop(heap)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < ny and 0 <= cc < nx and not done[rr, cc]:
                    done[rr, cc] = True
                    h[rr, cc] = max(h[rr, cc], v + 1e-4)
                    heapq.heappush(heap, (h[rr, cc], rr, cc))
    return h


def d8_main_stream(z: np.ndarray, min_cells: int = 400) -> list[tuple[int, int]]:
    """Row/column path of the largest stream: D8 steepest descent on the pit-filled DEM, accumulation,
    traced up from the outlet."""
    ny, nx = z.shape
    h = priority_flood(z)
    offs = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
    down = -np.ones((ny, nx), np.int64)
    best = np.zeros((ny, nx))
    for dr, dc in offs:
        nb = np.full((ny, nx), np.inf)
        rs, re_ = max(0, -dr), ny - max(0, dr)
        cs, ce = max(0, -dc), nx - max(0, dc)
        nb[rs:re_, cs:ce] = h[rs + dr:re_ + dr, cs + dc:ce + dc]
        drop = (h - nb) / np.hypot(dr, dc)
        better = drop > best
        best = np.where(better, drop, best)
        rr, cc = np.mgrid[0:ny, 0:nx]
        down = np.where(better, (rr + dr) * nx + (cc + dc), down)
    order = np.argsort(-h, axis=None)
    acc = np.ones(ny * nx)
    flat_down = down.ravel()
    for k in order:
        if flat_down[k] >= 0:
            acc[flat_down[k]] += acc[k]
    acc = acc.reshape(ny, nx)
    r, c = np.unravel_index(np.argmax(acc), acc.shape)
    path = [(int(r), int(c))]
    ups: dict[int, list[int]] = {}
    for k, t in enumerate(flat_down):
        if t >= 0:
            ups.setdefault(int(t), []).append(k)
    k = int(r) * nx + int(c)
    while True:
        cand = [u for u in ups.get(k, []) if acc.flat[u] >= min_cells]
        if not cand:
            break
        k = max(cand, key=lambda u: acc.flat[u])
        path.append(divmod(k, nx))
    return path[::-1]


def least_cost_path(z: np.ndarray, start: tuple[int, int], end: tuple[int, int], cell: float = 80.0) -> list[tuple[int, int]]:
    """Row/column path from start to end minimising length × (1 + 30·slope): how a road follows gentle ground (Dijkstra)."""
    import heapq

    ny, nx = z.shape
    h = z.astype(np.float64)
    dist = np.full((ny, nx), np.inf)
    prev = -np.ones((ny, nx), np.int64)
    dist[start] = 0.0
    heap = [(0.0, start[0], start[1])]
    while heap:
        d, r, c = heapq.heappop(heap)
        if (r, c) == end:
            break
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr or dc) and 0 <= rr < ny and 0 <= cc < nx:
                    run = cell * np.hypot(dr, dc)
                    nd = d + run * (1.0 + 30.0 * abs(h[rr, cc] - h[r, c]) / run)
                    if nd < dist[rr, cc]:
                        dist[rr, cc] = nd
                        prev[rr, cc] = r * nx + c
                        heapq.heappush(heap, (nd, rr, cc))
    path, k = [end], end[0] * nx + end[1]
    while prev.flat[k] >= 0:
        k = int(prev.flat[k])
        path.append(divmod(k, nx))
    return path[::-1]


def main(out_dir: str) -> None:
    import rasterio
    from rasterio.transform import from_origin

    z, west, north, dx, dy = load_dem()
    ny, nx = z.shape
    tif = os.path.join(out_dir, "jacksboro.tif")
    with rasterio.open(tif, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="int16", crs="EPSG:4326",
                       transform=from_origin(west, north, dx, dy), nodata=-32768, compress="deflate") as ds:
        ds.write(z, 1)

    def lonlat(r: float, c: float) -> list[float]:
        return [round(west + (c + 0.5) * dx, 6), round(north - (r + 0.5) * dy, 6)]

    stream = d8_main_stream(z)
    river = [lonlat(r, c) for r, c in stream[::3]] + [lonlat(*stream[-1])]
    top = np.unravel_index(np.argmax(z), z.shape)
    def cell(lon: float, lat: float) -> tuple[int, int]:
        return int((north - lat) / dy), int((lon - west) / dx)

    road_cells = least_cost_path(z, cell(-84.40, 36.53), cell(-84.09, 36.70))
    road = [lonlat(r, c) for r, c in road_cells[::4]] + [lonlat(*road_cells[-1])]
    features = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"kind": "river", "name": "main stream (D8)"},
         "geometry": {"type": "LineString", "coordinates": river}},
        {"type": "Feature", "properties": {"kind": "road", "name": "valley road (illustrative, a least-cost route)"},
         "geometry": {"type": "LineString", "coordinates": road}},
        {"type": "Feature", "properties": {"kind": "peak", "name": f"{int(z[top])} m"},
         "geometry": {"type": "Point", "coordinates": lonlat(*top)}},
    ]}
    with open(os.path.join(out_dir, "jacksboro_features.geojson"), "w", encoding="utf-8") as f:
        json.dump(features, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__)))
