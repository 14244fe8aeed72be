"""Benchmark the built-in renderer: primary rays per second with shadows, against a plain ray march.

    python benchmarks/bench_renderer.py            # 1024² views of a rough 1025² terrain, and a dome master
    python benchmarks/bench_renderer.py --quick    # 256² views of a 257² terrain (well under a minute)
    python benchmarks/bench_renderer.py --drape    # only: 10 000 line features draped on 1024² views, vs plain
    python benchmarks/bench_renderer.py --detail   # only: sub-cell detail and clouds on vs off, alternating

Two views: 2000 m above the ground pitched down 60°, and 20 m above the ground
looking horizontally across it; the sun 12° high so that shadows are long.
For each: the accelerated caster (maximum mip-map + closed-form bilinear hit)
with shadow rays (ended early by the sun bounds, and walked in full), alone
and inside the full renderer (shading, sky, haze), and
the reference (half-cell steps, then bisection, with shadow rays marched the
same way), with the share of pixels whose hit distance differs by more than 1%.
Then a complete antialiased dome master: five 90° faces and the stitch.

``--detail`` renders the same views plain, with sub-cell detail (render.detail,
amplitude 3 m) and with a cloud deck (render.clouds), alternating in one
process, and prints each one's time over the plain render's (the goal for detail
in the grazing view: at most 1.5×). The full run prints the same two lines per view.

``--drape`` renders the same views plain and with 10 000 line features
(random-walk polylines of 4 to 16 segments, 2 px wide) drawn on the ground, the
two alternating in one process, and prints the extra render time.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from farm.renderers.builtin import BuiltinRenderer, prepare, render_heightfield  # noqa: E402
from farm.renderers.builtin.sunmap import NO_BOUNDS, build_sun_bounds, trace_depth  # noqa: E402
from farm.renderers.builtin.reference import reference_depth  # noqa: E402
from farm.renderers.builtin.sky import sun_direction  # noqa: E402
from projections.camera import Camera  # noqa: E402
from terrain.heightfield import Heightfield  # noqa: E402

SUN = (135.0, 12.0)


def rough_terrain(n: int, spacing: float = 30.0, max_slope: float = 40.0, seed: int = 7) -> Heightfield:
    """Spectral fBm (β = 2) scaled so that its steepest cell slope is ``max_slope`` degrees."""
    rng = np.random.default_rng(seed)
    kx = np.fft.fftfreq(n)[None, :]
    ky = np.fft.fftfreq(n)[:, None]
    k = np.hypot(kx, ky)
    k[0, 0] = 1.0
    spec = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) / k**2.0
    spec[0, 0] = 0.0
    h = np.fft.ifft2(spec).real
    gy, gx = np.gradient(h, spacing)
    h *= math.tan(math.radians(max_slope)) / np.hypot(gx, gy).max()
    h -= h.min()
    return Heightfield(h.astype(np.float32), spacing)


def views(hf: Heightfield, size: int) -> dict[str, Camera]:
    x1, y1 = hf.extent[2], hf.extent[3]
    cx, cy = x1 / 2, y1 * 0.1
    ground = float(hf.heights[int(cy / hf.spacing), int(cx / hf.spacing)])
    mean = float(hf.heights.mean())
    return {
        "high (2000 m, pitch -60)": Camera((cx, cy, mean + 2000.0), heading=0.0, pitch=-60.0, fov=60.0, width=size, height=size),
        "low (20 m, level)": Camera((cx, cy, ground + 20.0), heading=10.0, pitch=0.0, fov=60.0, width=size, height=size),
    }


def best_of(fn, repeat: int) -> tuple[list[float], list[float]]:
    """(wall seconds, CPU seconds over all threads) of each of ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return walls, cpus


def rate(rays: int, walls: list[float], cpus: list[float], threads: int) -> str:
    """Wall-clock rate, and the rate the CPU time implies on ``threads`` uncontended cores (min and median run)."""
    wall, cpu, cpu_med = min(walls), min(cpus), float(np.median(cpus))
    return (f"{wall * 1000:8.1f} ms wall {rays / wall / 1e6:6.2f} M rays/s | {cpu * 1e9 / rays:5.0f} CPU-ns/ray"
            f" (median {cpu_med * 1e9 / rays:5.0f}) = {rays / cpu * threads / 1e6:6.2f} M rays/s"
            f" (median {rays / cpu_med * threads / 1e6:5.2f}) on {threads} free cores")


def main(argv=None) -> int:
    sys.stdout.reconfigure(line_buffering=True)  # figures appear as they are measured
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="256² views of a 257² terrain")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--drape", action="store_true", help="only the draped-lines comparison")
    ap.add_argument("--detail", action="store_true", help="only the detail and clouds comparison")
    args = ap.parse_args(argv)
    n, size = (257, 256) if args.quick else (1025, 1024)
    hf = rough_terrain(n)
    if args.drape:
        return drape(hf, size, args.repeat)
    if args.detail:
        print(f"terrain {n}x{n} at {hf.spacing:g} m; images {size}x{size}; load average {os.getloadavg()[0]:.1f}")
        for name, cam in views(hf, size).items():
            print(f"\n{name}:")
            detail_and_clouds(prepare(hf), cam, args.repeat)
        return 0
    prep = prepare(hf)
    acc = prep.accel
    sun = sun_direction(*SUN)
    settings = BuiltinRenderer(sun_heading=SUN[0], sun_elevation=SUN[1], shadows=True)
    print(f"terrain {n}x{n} at {hf.spacing:g} m, heights {acc.hmin:.0f}..{acc.hmax:.0f} m; images {size}x{size}; sun {SUN}")
    import numba

    threads = numba.get_num_threads()
    print(f"numba threads: {threads}; load average {os.getloadavg()[0]:.1f} (wall-clock rates suffer when other work runs)")
    rays = size * size
    build_sun_bounds(acc.heights, hf.spacing, sun)  # compile
    w_sb, c_sb = best_of(lambda: build_sun_bounds(acc.heights, hf.spacing, sun), args.repeat)
    sb = build_sun_bounds(acc.heights, hf.spacing, sun)
    print(f"sun bounds for shadow rays (once per terrain and sun): {min(w_sb) * 1000:.0f} ms wall, {min(c_sb):.2f} CPU-s")
    for name, cam in views(hf, size).items():
        dirs = cam.ray_directions()
        pos = np.asarray(cam.position, np.float64)
        d_acc = np.empty(dirs.shape[:2], np.float64)
        l_acc = np.empty(dirs.shape[:2], np.bool_)
        d_full = np.empty_like(d_acc)
        l_full = np.empty_like(l_acc)
        d_ref = np.empty_like(d_acc)
        l_ref = np.empty_like(l_acc)
        common = (acc.heights, acc.mip, acc.offsets, acc.widths, acc.top)
        args_acc = (*common, sb, 0.0, 0.0, hf.spacing, dirs, pos, sun, prep.normals, True, d_acc, l_acc)
        args_full = (*common, NO_BOUNDS, 0.0, 0.0, hf.spacing, dirs, pos, sun, prep.normals, True, d_full, l_full)
        trace_depth(*args_acc)  # compile / warm
        w_acc, c_acc = best_of(lambda: trace_depth(*args_acc), args.repeat)
        w_fw, c_fw = best_of(lambda: trace_depth(*args_full), args.repeat)
        render_heightfield(prep, cam.replace(width=8, height=8), settings)
        render_heightfield(prep, cam, settings)  # builds the sun bounds once (they are kept per terrain and sun)
        w_full, c_full = best_of(lambda: render_heightfield(prep, cam, settings), args.repeat)
        args_ref = (acc.heights, 0.0, 0.0, hf.spacing, dirs, pos, sun, prep.normals, True, d_ref, l_ref)
        reference_depth(*args_ref)
        w_ref, c_ref = best_of(lambda: reference_depth(*args_ref), 1)
        both = np.isfinite(d_acc) & np.isfinite(d_ref)
        differ = (np.isfinite(d_acc) != np.isfinite(d_ref))
        differ[both] = np.abs(d_acc[both] - d_ref[both]) > 0.01 * d_ref[both]
        ground = np.isfinite(d_acc)
        print(f"\n{name}: {ground.mean() * 100:.1f}% ground, {l_acc[ground].mean() * 100:.1f}% of it sunlit")
        print(f"  caster + shadow rays with sun bounds : {rate(rays, w_acc, c_acc, threads)}")
        print(f"  caster + full shadow walks           : {rate(rays, w_fw, c_fw, threads)}")
        print(f"  full renderer (shading, sky)         : {rate(rays, w_full, c_full, threads)}")
        print(f"  reference march + bisection          : {rate(rays, w_ref, c_ref, threads)}"
              f"  (caster {min(c_ref) / min(c_acc):.0f}x less CPU)")
        print(f"  hit distance differs > 1%: {differ.sum()} pixels ({differ.mean() * 100:.3f}%); "
              f"shadow differs from the reference's: {(l_acc != l_ref)[both].sum()} pixels; "
              f"sun bounds vs full walks: {(l_acc != l_full)[ground].sum()} pixels")
        detail_and_clouds(prep, cam, args.repeat)
    dome(hf, prep, settings, 256 if args.quick else 1024, args.repeat)
    return 0


def detail_and_clouds(prep, cam: Camera, repeat: int) -> None:
    """The full renderer plain, with sub-cell detail and with a cloud deck, alternating: times and ratios."""
    from dataclasses import replace

    from farm.renderers.builtin.clouds import Clouds
    from farm.renderers.builtin.detail import Detail

    plain = BuiltinRenderer(sun_heading=SUN[0], sun_elevation=SUN[1], shadows=True)
    variants = {"plain": plain, "detail": replace(plain, detail=Detail(amplitude=3.0)),
                "clouds": replace(plain, clouds=Clouds(coverage=0.5, height=float(prep.accel.hmax) + 500.0))}
    walls = {k: [] for k in variants}
    cpus = {k: [] for k in variants}
    for s in variants.values():  # compile, sun bounds
        render_heightfield(prep, cam.replace(width=8, height=8), s)
        render_heightfield(prep, cam, s)
    for _ in range(repeat):  # alternate, so that load changes hit all alike
        for k, s in variants.items():
            w, c = best_of(lambda: render_heightfield(prep, cam, s), 1)
            walls[k] += w
            cpus[k] += c
    rays = cam.width * cam.height
    for k in ("detail", "clouds"):
        print(f"  full renderer with {k:6s}: {min(walls[k]) * 1000:8.1f} ms wall, {min(cpus[k]):6.2f} CPU-s "
              f"({rays / min(cpus[k]) / 1e6:5.2f} M rays/CPU-s): {min(cpus[k]) / min(cpus['plain']):.2f}x the plain "
              f"render's CPU ({min(walls[k]) / min(walls['plain']):.2f}x wall; plain {min(walls['plain']) * 1000:.1f} ms, "
              f"{min(cpus['plain']):.2f} CPU-s, best of {repeat})")


def random_lines(hf: Heightfield, count: int, seed: int = 11):
    """``count`` random-walk polylines (4 to 16 steps of 20 to 200 m) spread over the terrain, as one SegmentSet."""
    from terrain.geo.features import SegmentSet

    rng = np.random.default_rng(seed)
    x1, y1 = hf.extent[2], hf.extent[3]
    steps = rng.integers(4, 17, count)
    xy0, xy1 = [], []
    for k in range(count):
        start = rng.uniform((0.0, 0.0), (x1, y1))
        turn = np.cumsum(rng.normal(0.0, 0.4, steps[k])) + rng.uniform(0.0, 2 * math.pi)
        walk = start + np.cumsum(rng.uniform(20.0, 200.0, steps[k])[:, None] * np.c_[np.cos(turn), np.sin(turn)], axis=0)
        pts = np.vstack([start, walk])
        xy0.append(pts[:-1])
        xy1.append(pts[1:])
    xy0, xy1 = np.concatenate(xy0), np.concatenate(xy1)
    m = len(xy0)
    rgba = np.tile(np.array([0.9, 0.7, 0.1, 1.0], np.float32), (m, 1))
    return SegmentSet(xy0, xy1, rgba, np.full(m, 2.0, np.float32), np.ones(m, bool))


def drape(hf: Heightfield, size: int, repeat: int) -> int:
    """Plain renders and renders with 10 000 draped lines, alternating, per view: the extra time."""
    from farm.renderers.builtin.drawings import Drawings

    prep = prepare(hf)
    settings = BuiltinRenderer(sun_heading=SUN[0], sun_elevation=SUN[1], shadows=True)
    from farm.renderers.builtin.drape import segment_block

    lines = Drawings(random_lines(hf, 10_000))
    seg = lines.segments
    segment_block(seg.xy0[:2], seg.xy1[:2], seg.rgba[:2], seg.width[:2], seg.pixels[:2])  # compile
    t = time.perf_counter()
    _scalars, block = segment_block(seg.xy0, seg.xy1, seg.rgba, seg.width, seg.pixels)
    built = time.perf_counter() - t
    print(f"terrain {hf.shape[1]}x{hf.shape[0]} at {hf.spacing:g} m; images {size}x{size}; 10000 lines = "
          f"{len(seg)} segments, 2 px wide; their grid (once per segment set) {built * 1000:.0f} ms, "
          f"{block.nbytes / 1e6:.0f} MB; load average {os.getloadavg()[0]:.1f}")
    for name, cam in views(hf, size).items():
        render_heightfield(prep, cam.replace(width=8, height=8), settings, drawings=lines)  # compile, sun bounds
        render_heightfield(prep, cam, settings)
        t = time.perf_counter()
        p = render_heightfield(prep, cam, settings, drawings=lines)  # the first: builds the segment grid
        first = time.perf_counter() - t
        plain_w, drape_w, plain_c, drape_c = [], [], [], []
        for _ in range(repeat):  # alternate, so that load changes hit both alike
            w, c = best_of(lambda: render_heightfield(prep, cam, settings), 1)
            plain_w += w
            plain_c += c
            w, c = best_of(lambda: render_heightfield(prep, cam, settings, drawings=lines), 1)
            drape_w += w
            drape_c += c
        plain = render_heightfield(prep, cam, settings)
        drawn = np.any(np.abs(p["rgb"] - plain["rgb"]) > 1e-6, axis=-1).mean()
        print(f"\n{name}: {drawn * 100:.1f}% of pixels show a line; first render with them "
              f"(segment grid built) {first * 1000:.0f} ms wall")
        for what, pw, dw in (("wall", plain_w, drape_w), ("CPU (all threads)", plain_c, drape_c)):
            a, b = min(pw), min(dw)
            print(f"  {what:18s}: plain {a * 1000:8.1f} ms, with 10 000 lines {b * 1000:8.1f} ms: "
                  f"{(b / a - 1) * 100:+.1f}% (best of {repeat}); medians {np.median(pw) * 1000:.1f} vs "
                  f"{np.median(dw) * 1000:.1f} ms: {(np.median(dw) / np.median(pw) - 1) * 100:+.1f}%")
    return 0


def dome(hf, prep, settings, size: int, repeat: int) -> None:
    """Five 90° faces, antialiased, and the stitch into an angular fisheye (dome master)."""
    from dataclasses import replace

    try:
        from projections import cube_to_fisheye  # type: ignore[attr-defined]
    except ImportError:
        cube_to_fisheye = None
    s = replace(settings, samples=4)
    x1, y1 = hf.extent[2], hf.extent[3]
    ground = float(hf.heights[int(y1 / 2 / hf.spacing), int(x1 / 2 / hf.spacing)])
    face_size = int(math.ceil(size / 2 * 1.0))  # 90° faces at the dome's resolution at the rim
    rig = {"f": (0.0, 0.0), "r": (90.0, 0.0), "l": (-90.0, 0.0), "b": (180.0, 0.0), "t": (0.0, 90.0)}
    cams = {f: Camera((x1 / 2, y1 / 2, ground + 50.0), heading=h, pitch=p, fov=90.0, width=face_size, height=face_size)
            for f, (h, p) in rig.items()}
    render_heightfield(prep, cams["f"].replace(width=8, height=8), s)
    if cube_to_fisheye is not None:  # warm (compile) the stitch once
        cube_to_fisheye({f: np.zeros((8, 8, 3), np.float32) for f in cams}, 16)
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    faces = {f: render_heightfield(prep, c, s) for f, c in cams.items()}
    t_faces = time.perf_counter() - t0
    stitched = "not stitched (projections.cube_to_fisheye not available)"
    if cube_to_fisheye is not None:
        t1 = time.perf_counter()
        try:
            cube_to_fisheye({f: p["rgb"] for f, p in faces.items()}, size)
            stitched = f"stitch {(time.perf_counter() - t1) * 1000:.0f} ms"
        except TypeError as exc:
            stitched = f"stitch not run ({exc})"
    cpu = time.process_time() - cpu0
    print(f"\ndome master {size}x{size} from five {face_size}² faces at 4 samples/pixel: faces {t_faces * 1000:.0f} ms wall, "
          f"{stitched}; {cpu:.2f} CPU-seconds in all")


if __name__ == "__main__":
    sys.exit(main())
