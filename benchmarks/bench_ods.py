"""Benchmark ODS rendering: stereo dome masters and panoramas through the built-in renderer's per-pixel ray loop.

    python benchmarks/bench_ods.py            # 2048² dome master per eye of a rough 1025² terrain, 4 samples/pixel
    python benchmarks/bench_ods.py --quick    # 512² per eye of a 257² terrain (seconds)
    python benchmarks/bench_ods.py --slit 1024   # the slit route's error against the direct rays, 1024 per eye

The issue's goal: a 2048² ODS fisheye dome master (both eyes) of a 1025²
terrain at 4 samples per pixel in at most 6 CPU-seconds. The camera stands
50 m above the middle of the terrain (bench_renderer.py's dome master); the
sun 12 degrees high, shadows on. Two domes: tilt 0 (the upper hemisphere, as
bench_renderer's) and tilt 60 (most of the dome on the ground), and a 4096-wide
top-bottom ODS panorama at the same sampling. CPU-seconds are the process's
CPU time over all threads (``time.process_time``), the figure that does not
depend on how many other programs share the cores.

``--slit WIDTH`` measures instead how far the slit route (projections/slit.py,
for pinhole-only renderers) lands from the direct per-pixel rays, in pixels of
a WIDTH-per-eye top-bottom panorama with real eyes (IPD 0.064 m, falloff from
60 degrees), in two analytic scenes: a sphere 30 IPDs (1.92 m) about the head,
and level ground 1.7 m below it (a standing viewer) with a far sphere beyond.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.bench_renderer import SUN, best_of, rough_terrain  # noqa: E402
from farm.renderers.builtin import BuiltinRenderer, prepare, render_heightfield  # noqa: E402
from projections.ods import OdsFisheyeRig, OdsRig  # noqa: E402
from projections.camera import Camera  # noqa: E402


def main(argv=None) -> int:
    sys.stdout.reconfigure(line_buffering=True)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="512² per eye of a 257² terrain")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--slit", type=int, metavar="WIDTH", help="measure the slit route's error at WIDTH per eye")
    args = ap.parse_args(argv)
    if args.slit:
        slit_table(args.slit)
        return 0
    n, size = (257, 512) if args.quick else (1025, 2048)
    hf = rough_terrain(n)
    prep = prepare(hf)
    settings = BuiltinRenderer(sun_heading=SUN[0], sun_elevation=SUN[1], shadows=True, samples=args.samples)
    import numba

    threads = numba.get_num_threads()
    x1, y1 = hf.extent[2], hf.extent[3]
    ground = float(hf.heights[int(y1 / 2 / hf.spacing), int(x1 / 2 / hf.spacing)])
    camera = Camera((x1 / 2, y1 / 2, ground + 50.0), heading=0.0, fov=90.0)
    print(f"terrain {n}x{n} at {hf.spacing:g} m; {args.samples} samples/pixel (adaptive); numba threads {threads}; "
          f"load average {os.getloadavg()[0]:.1f}")
    rigs = {
        f"ODS dome master {size}² per eye, tilt 0": OdsFisheyeRig(size=size, ipd=1.0, zero_parallax=500.0),
        f"ODS dome master {size}² per eye, tilt 60": OdsFisheyeRig(size=size, tilt=60.0, ipd=1.0, zero_parallax=500.0),
        f"ODS panorama {2 * size}x{size} top-bottom": OdsRig(width=2 * size, ipd=1.0, zero_parallax=500.0),
    }
    for name, rig in rigs.items():
        views = rig.views(camera)
        for v in views:  # compile (or load numba's cache), build the sun bounds
            render_heightfield(prep, v.camera.replace(width=8, height=8, rays=v.camera.rays.replace(width=8, height=8)),
                               settings)
        render_heightfield(prep, views[0].camera, settings)

        def frame():
            for v in views:
                render_heightfield(prep, v.camera, settings)

        walls, cpus = best_of(frame, args.repeat)
        pixels = sum(v.camera.width * v.camera.height for v in views)
        print(f"{name}: {min(cpus):.2f} CPU-s (median {sorted(cpus)[len(cpus) // 2]:.2f}), {min(walls):.2f} s wall "
              f"for {len(views)} image(s), {pixels / 1e6:.1f} M pixels; {min(cpus) * 1e9 / pixels:.0f} CPU-ns/pixel")
    mono_cube(prep, settings, camera, size, args.repeat)
    return 0


def mono_cube(prep, settings, camera, size: int, repeat: int) -> None:
    """For scale: one mono dome master the usual way, five cube faces (size/2 each) and the stitch."""
    from projections import cube_to_fisheye
    from projections.rigs import FisheyeRig

    rig = FisheyeRig(size=size, face_size=size // 2)
    views = rig.views(camera)
    for v in views:
        render_heightfield(prep, v.camera.replace(width=8, height=8), settings)
    cube_to_fisheye({v.name: np.zeros((8, 8, 3), np.float32) for v in views}, 16)

    def frame():
        faces = {v.name: render_heightfield(prep, v.camera, settings)["rgb"] for v in views}
        cube_to_fisheye(faces, size)

    walls, cpus = best_of(frame, repeat)
    print(f"for scale, a mono dome master {size}² tilt 0 from five {size // 2}² cube faces and the stitch: "
          f"{min(cpus):.2f} CPU-s, {min(walls):.2f} s wall")


def slit_table(width: int) -> None:
    """Max and 99th-percentile error (pixels) of the slit route for a few (strips, bands) and the default."""
    from projections.ods import default_slits
    from projections.rays import RayImage
    from projections.slit import ground, slit_error, sphere, slit_tiles

    img = RayImage("equirect", width, width, eye="top_bottom", ipd=0.064)
    scenes = {"sphere 1.92 m": sphere(30 * 0.064), "ground 1.7 m below": ground(1.7, 1000.0)}
    k = width // 1024 or 1
    choices = [(32 * k, 2 * k), (32 * k, 4 * k), (64 * k, 8 * k), default_slits(width)]
    print(f"slit route vs direct rays, {width} per eye (top-bottom), IPD 0.064 m, falloff from 60 degrees")
    for strips, bands in dict.fromkeys(choices):
        tiles = len(slit_tiles(img, strips, bands))
        cells = []
        for name, scene in scenes.items():
            e = slit_error(img, strips, bands, scene)
            cells.append(f"{name}: max {np.nanmax(e):.2f} px, 99% {np.nanpercentile(e, 99):.2f} px")
        label = " (default)" if (strips, bands) == default_slits(width) else ""
        print(f"  {strips:4d} strips, {bands:2d} bands per cap{label}: {tiles} tiles per frame; " + "; ".join(cells))
    no_fall = img.replace(falloff=None)
    strips = default_slits(width)[0]
    e = np.nanmax(slit_error(no_fall, strips, 1, sphere(30 * 0.064)))
    print(f"  without the falloff, {strips} strips, 1 band: sphere max {e:.3f} px "
          f"(hand estimate IPD·W/(4·N·D) = {0.064 * width / (4 * strips * 30 * 0.064):.3f})")


if __name__ == "__main__":
    sys.exit(main())
