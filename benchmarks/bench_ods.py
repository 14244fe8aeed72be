"""Benchmark ODS rendering: stereo dome masters and panoramas through the built-in renderer's per-pixel ray loop.

    python benchmarks/bench_ods.py            # 2048² dome master per eye of a rough 1025² terrain, 4 samples/pixel
    python benchmarks/bench_ods.py --quick    # 512² per eye of a 257² terrain (seconds)

The issue's goal: a 2048² ODS fisheye dome master (both eyes) of a 1025²
terrain at 4 samples per pixel in at most 6 CPU-seconds. The camera stands
50 m above the middle of the terrain (bench_renderer.py's dome master); the
sun 12 degrees high, shadows on. Two domes: tilt 0 (the upper hemisphere, as
bench_renderer's) and tilt 60 (most of the dome on the ground), and a 4096-wide
top-bottom ODS panorama at the same sampling. CPU-seconds are the process's
CPU time over all threads (``time.process_time``), the figure that does not
depend on how many other programs share the cores.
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
    args = ap.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
