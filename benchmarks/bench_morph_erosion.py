"""Benchmark: Beier–Neely morph (numba) against a vectorised numpy reference; erosion at a fixed step count.

    python benchmarks/bench_morph_erosion.py            # morph 2048², 8 line pairs; erosion 1024²
    python benchmarks/bench_morph_erosion.py --quick    # 512² and 256², under a minute
    python benchmarks/bench_morph_erosion.py --pipe     # only the virtual-pipe model, both sediment transports

Prints wall times (best of --repeat) with the CPU time of that run summed over
threads (on a shared machine the wall time also counts waiting for a core), the
speed-up of the numba kernels over numpy, the largest difference between the two
implementations, and erosion's mass drift.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from terrain.erosion import hydraulic_erosion, thermal_erosion  # noqa: E402
from terrain.generators import fbm  # noqa: E402
from terrain.morph import _morph_numpy, morph  # noqa: E402
from terrain.pipe_erosion import pipe_erosion_state  # noqa: E402


CPU: dict[int, float] = {}


def best(fn, repeat: int) -> tuple[float, object]:
    """Best wall time of ``repeat`` runs; the CPU time of that run (all threads) goes to CPU[id(result)]."""
    out, best_wall, best_cpu = None, math.inf, math.inf
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if wall < best_wall:
            best_wall, best_cpu = wall, cpu
    CPU[id(out)] = best_cpu
    return best_wall, out


def cpu(obj) -> str:
    return f"(cpu {CPU[id(obj)]:.3f} s)"


def thermal_numpy(h: np.ndarray, iterations: int, talus_angle: float, rate: float, spacing: float) -> np.ndarray:
    """The same talus scheme as terrain.erosion.thermal_erosion, written with whole-array numpy operations."""
    h = h.astype(np.float64).copy()
    ny, nx = h.shape
    talus = math.tan(math.radians(talus_angle)) * spacing
    offs = [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)]
    for _ in range(iterations):
        p = np.pad(h, 1, constant_values=np.inf)  # no flow off the grid
        ex = np.stack([h - p[1 + dj:1 + dj + ny, 1 + di:1 + di + nx] - talus * math.hypot(di, dj) for di, dj in offs])
        ex = np.where(ex > 0, ex, 0.0)
        total = ex.sum(0)
        moved = rate * 0.5 * ex.max(0)
        flow = np.where(total > 0, ex * (moved / np.where(total > 0, total, 1.0)), 0.0)
        new = h - flow.sum(0)
        for k, (di, dj) in enumerate(offs):
            f = np.pad(flow[k], 1)
            new += f[1 - dj:1 - dj + ny, 1 - di:1 - di + nx]
        h = new
    return h


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes: finishes in well under a minute")
    ap.add_argument("--repeat", type=int, default=None, help="runs per timing, best taken (default 3, quick 2)")
    ap.add_argument("--pipe", action="store_true", help="only the virtual-pipe model (both sediment transports)")
    ap.add_argument("--steps", type=int, default=None, help="virtual-pipe steps (default 200, quick 50)")
    args = ap.parse_args(argv)
    n_morph, n_erode = (512, 256) if args.quick else (2048, 1024)
    repeat = args.repeat or (2 if args.quick else 3)
    iterations, droplets = (50, 20_000) if args.quick else (100, 200_000)
    pipe_steps = args.steps or (50 if args.quick else 200)

    print(f"numba threads: {__import__('numba').get_num_threads()}, cores: {os.cpu_count()}")
    h = (fbm(n_erode, seed=3, scale=n_erode / 6, gain=0.6).astype(np.float64) * 2000 + 2000).astype(np.float32)
    if args.pipe:
        bench_pipe(h, n_erode, pipe_steps, repeat)
        return
    rng = np.random.default_rng(0)
    start = fbm(n_morph, seed=1, scale=n_morph / 8).astype(np.float64) * 500
    stop = fbm(n_morph, seed=2, scale=n_morph / 8).astype(np.float64) * 500
    ls = rng.random((8, 2, 2)) * n_morph
    lt = ls + rng.normal(0, n_morph / 20, ls.shape)
    morph(start[:64, :64], stop[:64, :64], ls / 32, lt / 32, 0.5)  # compile outside the timing
    t_nb, a = best(lambda: morph(start, stop, ls, lt, 0.5), repeat)
    t_np, b = best(lambda: _morph_numpy(start, stop, ls, lt, 0.5), max(1, repeat - 1))
    print(f"morph {n_morph}² × 8 line pairs: numba {t_nb:.3f} s {cpu(a)}, numpy {t_np:.3f} s {cpu(b)}, "
          f"ratio {t_np / t_nb:.1f}×, max |difference| {np.abs(a - b).max():.2e} m, "
          f"{n_morph * n_morph / t_nb / 1e6:.1f} Mpixel/s")

    thermal_erosion(h[:32, :32], iterations=1, spacing=30.0)
    t_th, res = best(lambda: thermal_erosion(h, iterations=iterations, talus_angle=15.0, spacing=30.0),
                               repeat)
    eroded, rep = res
    t_thn, ref = best(lambda: thermal_numpy(h, iterations, 15.0, 0.5, 30.0), 1)
    print(f"thermal {n_erode}², {iterations} iterations: numba {t_th:.3f} s {cpu(res)}, numpy {t_thn:.3f} s {cpu(ref)}, "
          f"ratio {t_thn / t_th:.1f}×, max |difference| {np.abs(eroded - ref).max():.2e} m "
          f"(largest change {np.abs(eroded - h).max():.1f} m), "
          f"relative mass drift {rep.relative_drift:.1e}")
    hydraulic_erosion(h[:32, :32], droplets=10, spacing=30.0)
    t_hy, res = best(lambda: hydraulic_erosion(h, droplets=droplets, seed=1, spacing=30.0), repeat)
    rep = res[1]
    print(f"hydraulic {n_erode}², {droplets} droplets × ≤30 steps: {t_hy:.3f} s {cpu(res)} "
          f"({droplets / t_hy / 1e3:.0f} k droplets/s), outflow {rep.outflow / rep.volume_before:.1e} of the volume, "
          f"relative mass drift {rep.relative_drift:.1e}")
    bench_pipe(h, n_erode, pipe_steps, repeat)


def bench_pipe(h: np.ndarray, n: int, steps: int, repeat: int) -> None:
    """The virtual-pipe model with each sediment transport: time, mass drift, what the fixer moved."""
    pipe_erosion_state(h[:32, :32], steps=2, spacing=30.0)  # compile outside the timing
    # the flux form (the default) needs no fixer; semi-Lagrangian (the default before) with and without it
    runs = {key: (math.inf, None) for key in (("flux", False), ("semi-lagrangian", True), ("semi-lagrangian", False))}
    for _ in range(repeat):
        for key in runs:
            t, st = best(lambda: pipe_erosion_state(h, steps=steps, spacing=30.0, rain=0.002, capacity=0.05,
                                                    rain_variation=0.5, seed=1, advection=key[0],
                                                    conserve=key[1]), 1)
            if t < runs[key][0]:
                runs[key] = (t, st)
    base = runs["flux", False][0]
    for (advection, conserve), (t, st) in runs.items():
        rep = st.report
        displaced = np.abs(st.heights - h).sum() * 900.0
        print(f"pipe {n}², {steps} steps of {st.dt:.3f} s, {advection}, fixer {'on' if conserve else 'off'}: "
              f"{t:.3f} s {cpu(st)} ({t / base:.2f}× the flux form), "
              f"{n * n * steps / t / 1e6:.1f} M cell-steps/s, volume displaced {displaced:.4g} m³, "
              f"largest change {np.abs(st.heights - h).max():.2f} m, outflow {rep.outflow / rep.volume_before:.1e} "
              f"of the volume, relative mass drift {rep.relative_drift:.1e}, fixer moved {st.mass_correction:.3g} m³ "
              f"({st.mass_correction / max(displaced, 1e-30):.2g}× the volume displaced), "
              f"water budget drift {st.water_drift / st.rain:.1e}")
    a, b = runs["semi-lagrangian", True][1], runs["flux", False][1]
    da, db = a.heights - h, b.heights - h
    print(f"semi-Lagrangian + fixer against flux form: correlation of the height changes "
          f"{np.corrcoef(da.ravel(), db.ravel())[0, 1]:.3f}, rms change {np.sqrt(np.mean(da ** 2)):.3f} m "
          f"against {np.sqrt(np.mean(db ** 2)):.3f} m")

if __name__ == "__main__":
    main()
