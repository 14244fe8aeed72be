"""Benchmark: fBm (8 octaves of improved Perlin) against opensimplex (numba) and pyfastnoiselite.

    python benchmarks/bench_terrain_noise.py            # 2048² grid
    python benchmarks/bench_terrain_noise.py --quick    # 512² grid (a few seconds)

Each library computes the same job: an n×n grid of 8-octave fractal noise,
lacunarity 2, gain 0.5. Timings are the best of --repeat runs after a warm-up
(numba compilation is reported apart). tgs-farm's kernel is numba-parallel, so it
is timed with all threads and with one; opensimplex's numba kernels are serial and
pyfastnoiselite is single-threaded C. Ratios are other / ours (> 1: ours is faster).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="512² instead of 2048²")
    ap.add_argument("--size", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--octaves", type=int, default=8)
    args = ap.parse_args()
    n = args.size or (512 if args.quick else 2048)
    octs = args.octaves
    scale = n / 8.0  # first-octave wavelength: 8 features across the grid

    import numba

    from terrain.generators import fbm

    t = time.perf_counter()
    fbm(16, 0, octaves=2)
    compile_s = time.perf_counter() - t
    threads = numba.get_num_threads()
    results: dict[str, float] = {}
    results[f"tgs-farm fbm ({threads} threads)"] = best(lambda: fbm(n, 1, octaves=octs, scale=scale), args.repeat)
    numba.set_num_threads(1)
    results["tgs-farm fbm (1 thread)"] = best(lambda: fbm(n, 1, octaves=octs, scale=scale), args.repeat)
    numba.set_num_threads(threads)

    try:
        import opensimplex

        opensimplex.seed(1)
        coords = np.arange(n, dtype=np.float64) / scale

        def simplex():
            total = np.zeros((n, n))
            f, a = 1.0, 1.0
            for _ in range(octs):
                total += a * opensimplex.noise2array(coords * f, coords * f)
                f *= 2.0
                a *= 0.5
            return total

        simplex_small = np.arange(8, dtype=np.float64)
        t = time.perf_counter()
        opensimplex.noise2array(simplex_small, simplex_small)
        os_compile = time.perf_counter() - t
        results["opensimplex noise2array × 8 (numba)"] = best(simplex, args.repeat)
    except ImportError:
        os_compile = float("nan")
        print("opensimplex not installed: skipped")

    try:
        from pyfastnoiselite.pyfastnoiselite import FastNoiseLite, FractalType, NoiseType

        noise = FastNoiseLite(1)
        noise.noise_type = NoiseType.NoiseType_Perlin
        noise.fractal_type = FractalType.FractalType_FBm
        noise.fractal_octaves = octs
        noise.fractal_lacunarity = 2.0
        noise.fractal_gain = 0.5
        noise.frequency = 1.0 / scale
        yy, xx = np.mgrid[0:n, 0:n]
        pts = np.ascontiguousarray(np.vstack([xx.ravel(), yy.ravel()]).astype(np.float32))
        results["pyfastnoiselite FBm Perlin (C)"] = best(lambda: noise.gen_from_coords(pts), args.repeat)
    except ImportError:
        print("pyfastnoiselite not installed: skipped")

    ours = results[f"tgs-farm fbm ({threads} threads)"]
    ours1 = results["tgs-farm fbm (1 thread)"]
    print(f"fBm {n}×{n}, {octs} octaves, best of {args.repeat} (numba compile/cache load: ours {compile_s:.2f} s, "
          f"opensimplex {os_compile:.2f} s)")
    print(f"{'method':<40} {'seconds':>9} {'Mpix/s':>8} {'÷ ours':>8} {'÷ ours 1-thread':>16}")
    for name, sec in results.items():
        print(f"{name:<40} {sec:9.3f} {n * n / sec / 1e6:8.1f} {sec / ours:8.2f} {sec / ours1:16.2f}")


if __name__ == "__main__":
    main()
