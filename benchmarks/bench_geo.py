"""Reprojecting a lon/lat DEM to UTM: terrain.geo.read_dem against the bare rasterio.warp.reproject call.

    python benchmarks/bench_geo.py                 # 10 000 × 10 000 float32 cells of 1″ (400 MB), about 1 GB peak
    python benchmarks/bench_geo.py --size 2000     # a quick run

A synthetic DEM of SIZE × SIZE cells of 1″ around 45.5°N 9.5°E (EPSG:4326, float32 GeoTIFF, tiled) is
written once into a temporary folder. Then, each in a fresh child process (so that one's memory does
not hide the other's, and each starts with cold caches of its own):

- **bare**: what gdalwarp does, with the same output grid: open the file, read band 1, one
  ``rasterio.warp.reproject`` call (bilinear, GDAL's defaults) into a float32 array;
- **ours**: ``terrain.geo.read_dem(path)``: headers, the grid plan (CRS, spacing, inscribed extent), the
  void check, the same reproject call, units, the Heightfield.

Printed: wall and CPU seconds of each (best of --repeat), their ratios (goal ≤ 1.2), and each one's peak memory
(the child's VmHWM less its resident size before the work) against the output array's size (goal < 3×).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEP = 1.0 / 3600.0
WEST, NORTH = 8.1, 46.9


def _status_kib(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def make_dem(path: str, size: int) -> None:
    """Rolling hills (a few sines) with 1″ cells, written row band by row band (never the whole array twice)."""
    import rasterio
    from rasterio.transform import from_origin

    transform = from_origin(WEST, NORTH, STEP, STEP)
    x = np.arange(size, dtype=np.float32) * np.float32(2 * np.pi / 1500)
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1, dtype="float32", crs="EPSG:4326",
                       transform=transform, tiled=True, blockxsize=512, blockysize=512) as ds:
        band = 1024
        for r0 in range(0, size, band):
            rows = np.arange(r0, min(size, r0 + band), dtype=np.float32)[:, None] * np.float32(2 * np.pi / 1100)
            z = 800 + 400 * np.sin(x)[None, :] * np.cos(rows) + 120 * np.sin(3.1 * x[None, :] + 2.3 * rows)
            ds.write(z.astype(np.float32), 1, window=((r0, r0 + z.shape[0]), (0, size)))


def child(mode: str, path: str) -> dict:
    """One measured run in this (fresh) process."""
    sys.path.insert(0, ROOT)
    import rasterio
    from rasterio.enums import Resampling
    from rasterio.warp import reproject

    from terrain.geo import read_dem
    from terrain.geo.dem import plan_grid, read_headers
    from terrain.geo.source import DemSource

    grid = plan_grid(read_headers(DemSource(path=path)), DemSource(path=path))  # the bare call's destination
    base = _status_kib("VmRSS")
    t0, c0 = time.perf_counter(), time.process_time()
    if mode == "bare":
        with rasterio.open(path) as ds:
            z = ds.read(1)
            src_transform, src_crs = ds.transform, ds.crs
        out = np.empty((grid.ny, grid.nx), np.float32)
        reproject(z, out, src_transform=src_transform, src_crs=src_crs, dst_transform=grid.transform,
                  dst_crs=grid.crs, dst_nodata=float("nan"), resampling=Resampling.bilinear)
        shape, finite = out.shape, float(np.isfinite(out).mean())
    else:
        hf = read_dem(path)
        shape, finite = hf.shape, float(np.isfinite(hf.heights).mean())
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"mode": mode, "seconds": seconds, "cpu": cpu, "peak_kib": _status_kib("VmHWM") - base, "shape": list(shape),
            "out_bytes": shape[0] * shape[1] * 4, "finite": finite}


def run_child(mode: str, path: str) -> dict:
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", mode, path], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=10_000, help="DEM cells a side (default 10000; 2000 for a quick run)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each, alternating; the best is reported")
    parser.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(*args.child)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"dem{args.size}.tif")
        t0 = time.perf_counter()
        make_dem(path, args.size)
        print(f"DEM {args.size} x {args.size} float32 lon/lat cells of 1\" ({os.path.getsize(path) / 2**20:.0f} MiB) "
              f"written in {time.perf_counter() - t0:.1f} s")
        runs: dict[str, list[dict]] = {"bare": [], "ours": []}
        for k in range(args.repeat):
            for mode in (("bare", "ours") if k % 2 == 0 else ("ours", "bare")):
                runs[mode].append(run_child(mode, path))
        best = {m: min(r, key=lambda d: d["seconds"]) for m, r in runs.items()}
        cpu = {m: min(d["cpu"] for d in r) for m, r in runs.items()}
        out_mib = best["ours"]["out_bytes"] / 2**20
        ny, nx = best["ours"]["shape"]
        print(f"output {nx} x {ny} float32 ({out_mib:.0f} MiB), {best['ours']['finite']:.4f} of it finite")
        for mode, label in (("bare", "rasterio.warp.reproject alone"), ("ours", "terrain.geo.read_dem")):
            b = best[mode]
            times = ", ".join(f"{r['seconds']:.2f}" for r in runs[mode])
            print(f"{label:<32} {b['seconds']:7.2f} s wall (runs: {times}), {cpu[mode]:.2f} s CPU   "
                  f"peak +{b['peak_kib'] / 1024:.0f} MiB = "
                  f"{b['peak_kib'] * 1024 / b['out_bytes']:.2f} x the output")
        ratio = best["ours"]["seconds"] / best["bare"]["seconds"]
        print(f"CPU time ratio ours/bare {cpu['ours'] / cpu['bare']:.3f} (less disturbed by other load than wall time)")
        mem = best["ours"]["peak_kib"] * 1024 / best["ours"]["out_bytes"]
        print(f"time ratio ours/bare {ratio:.3f} (goal <= 1.2: {'met' if ratio <= 1.2 else 'NOT met'}); "
              f"our peak {mem:.2f} x the output (goal < 3: {'met' if mem < 3 else 'NOT met'})")


if __name__ == "__main__":
    main()
