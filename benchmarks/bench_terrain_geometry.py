"""Benchmark: Delaunay (Triangle vs Qhull), contouring (contourpy vs skimage), and the reduction kernel.

    pip install -e '.[bench]'                              # scikit-image, the contour contender
    python benchmarks/bench_terrain_geometry.py            # 600,000 points, 2048² grid
    python benchmarks/bench_terrain_geometry.py --quick    # 100,000 points, 1024² grid (< 1 min)

Prints each timing (best of --repeat runs, the contenders interleaved) and the ratios, in one run.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def race(fns: dict, repeat: int) -> dict:
    """Best time of each function, the runs interleaved (a, b, a, b …) so load changes hit all alike."""
    times = {k: [] for k in fns}
    outs = {}
    for _ in range(repeat):
        for k, fn in fns.items():
            t = time.perf_counter()
            outs[k] = fn()
            times[k].append(time.perf_counter() - t)
    return {k: (min(times[k]), outs[k]) for k in fns}


def terrain_grid(n: int) -> np.ndarray:
    try:
        from terrain.generators import fbm

        return 400.0 * np.asarray(fbm((n, n), seed=7, octaves=8, scale=n / 4), dtype=np.float64)
    except ImportError:  # before the generators land: a sum of waves with similar detail
        y, x = np.mgrid[0:n, 0:n] / n
        return sum(400 / 2 ** k * np.sin(2 ** k * 7 * x + k) * np.cos(2 ** k * 5 * y - k) for k in range(8))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller inputs, under a minute")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n_pts, n_grid = (100_000, 1024) if args.quick else (600_000, 2048)

    import contourpy
    import scipy

    try:
        import skimage
        import skimage.measure
    except ImportError:
        sys.exit("this benchmark compares contourpy with scikit-image: install the bench extra, "
                 "pip install -e '.[bench]'")
    import triangle
    from scipy.spatial import Delaunay

    from terrain.contours import contour_levels, contour_lines
    from terrain.heightfield import Heightfield
    from terrain.points import SpotHeights
    from terrain.reduction import thin, thin_adaptive

    print(f"numpy {np.__version__}, scipy {scipy.__version__}, triangle {getattr(triangle, '__version__', '?')}, "
          f"contourpy {contourpy.__version__}, scikit-image {skimage.__version__}; {os.cpu_count()} CPUs")

    # -- Delaunay --------------------------------------------------------------------------------
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1, (n_pts, 2)) * [42_000, 64_000]  # Bourke's survey area, 42 × 64 km
    r = race({"triangle": lambda: triangle.triangulate({"vertices": xy}, "Q")["triangles"],
              "qhull": lambda: Delaunay(xy)}, args.repeat)
    (t_tri, tris), (t_qh, dl) = r["triangle"], r["qhull"]
    assert len(tris) == len(dl.simplices)
    print(f"\nDelaunay of {n_pts:,} points ({len(tris):,} triangles)")
    print(f"  triangle        {t_tri:8.3f} s")
    print(f"  scipy Qhull     {t_qh:8.3f} s")
    print(f"  ratio Qhull / triangle = {t_qh / t_tri:.1f}×  (terrain.tin uses triangle)")

    # -- reduction ---------------------------------------------------------------------------------
    z = 300 * np.sin(xy[:, 0] / 4000) * np.cos(xy[:, 1] / 6000) + 0.01 * xy[:, 1]
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], z)
    thin(SpotHeights(pts.xyz[:100]), 1000.0)  # numba compile / cache load outside the timing
    thin_adaptive(SpotHeights(pts.xyz[:100]), 1000.0, 10.0)
    print(f"\nBourke's filter on {n_pts:,} spot heights (incl. the TIN triangle count)")
    for d in (1000.0, 3000.0, 5000.0):
        t, r = best(lambda: thin(pts, d), args.repeat)
        print(f"  d = {d / 1000:g} km   {t:8.3f} s   {r.n_kept:7,} points, {r.n_triangles:7,} triangles")
    t, r = best(lambda: thin_adaptive(pts, 1000.0, 10.0), args.repeat)
    print(f"  adaptive d = 1 km, dz = 10 m  {t:6.3f} s   {r.n_kept:7,} points, {r.n_triangles:7,} triangles")

    # -- contours ----------------------------------------------------------------------------------
    h = terrain_grid(n_grid)
    levels = contour_levels(h.min(), h.max(), (h.max() - h.min()) / 25)
    hf = Heightfield(h.astype(np.float32), spacing=30.0)

    def with_contourpy():
        gen = contourpy.contour_generator(z=h, name="serial", line_type=contourpy.LineType.Separate)
        return [gen.lines(lev) for lev in levels]

    def with_skimage():
        return [skimage.measure.find_contours(h, lev) for lev in levels]

    r = race({"contourpy": with_contourpy, "skimage": with_skimage,
              "terrain": lambda: contour_lines(hf, levels=levels)}, args.repeat)
    (t_cp, a), (t_sk, b), (t_tc, cs) = r["contourpy"], r["skimage"], r["terrain"]
    n_a = sum(len(x) for x in a)
    n_b = sum(len(x) for x in b)
    print(f"\nContours of a {n_grid}² grid at {len(levels)} levels ({n_a:,} lines contourpy, {n_b:,} skimage)")
    print(f"  contourpy (serial)          {t_cp:8.3f} s")
    print(f"  skimage.find_contours       {t_sk:8.3f} s")
    print(f"  terrain.contour_lines (contourpy, world metres)  {t_tc:8.3f} s")
    print(f"  ratio skimage / contourpy = {t_sk / t_cp:.1f}×")


if __name__ == "__main__":
    main()
