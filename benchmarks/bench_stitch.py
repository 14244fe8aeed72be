"""Cube faces → equirect panorama and → dome master: per-frame time, against py360convert, ffmpeg and memory bandwidth.

    python benchmarks/bench_stitch.py            # 6 × 1024² RGB float32 → 4096×2048 and → 2048²
    python benchmarks/bench_stitch.py --quick    # 6 × 256² → 1024×512 and → 512² (under a minute)

Steady state: the remap is built once per geometry (its time is printed
apart) and each frame is then timed; the figure is the best of the repeats (the median
is printed beside it), as other processes share the machine. The faces hold the analytic scene of the
tests (each face pixel its own direction), so the same run measures angular
error: in local face pixels (the angle a face pixel spans where the sample
falls) and in face-centre pixels (2/N radians).

The bandwidth bound is the time to read the faces and write the output once,
at the rate a large ``np.copyto`` moves bytes (read + write counted).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from projections import cube_to_equirect, cube_to_fisheye, equirect_remap, fisheye_remap  # noqa: E402

TABLE = {
    "f": lambda a, b: (a, b, np.ones_like(a)),
    "r": lambda a, b: (np.ones_like(a), b, -a),
    "b": lambda a, b: (-a, b, -np.ones_like(a)),
    "l": lambda a, b: (-np.ones_like(a), b, a),
    "t": lambda a, b: (a, np.ones_like(a), -b),
    "d": lambda a, b: (a, -np.ones_like(a), b),
}


def scene(n: int) -> dict[str, np.ndarray]:
    j = np.arange(n)
    a, b = np.meshgrid(2 * (j + 0.5) / n - 1, 1 - 2 * (j + 0.5) / n)
    out = {}
    for f, fn in TABLE.items():
        d = np.stack(fn(a, b), -1)
        out[f] = (d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(np.float32)
    return out


def equirect_truth(width: int) -> np.ndarray:
    h = width // 2
    lam = 2 * np.pi * ((np.arange(width) + 0.5) / width - 0.5)
    phi = np.pi * (0.5 - (np.arange(h) + 0.5) / h)
    lam, phi = np.meshgrid(lam, phi)
    return np.stack([np.cos(phi) * np.sin(lam), np.sin(phi), np.cos(phi) * np.cos(lam)], -1)


def fisheye_truth(size: int) -> tuple[np.ndarray, np.ndarray]:
    j = np.arange(size)
    x, y = np.meshgrid(2 * (j + 0.5) / size - 1, 1 - 2 * (j + 0.5) / size)
    r = np.hypot(x, y)
    th, phi = r * np.pi / 2, np.arctan2(y, x)
    return np.stack([np.sin(th) * np.cos(phi), np.cos(th), -np.sin(th) * np.sin(phi)], -1), r <= 1


def angular_error(img: np.ndarray, want: np.ndarray, n: int) -> tuple[float, float, float]:
    """(mean, max) in local face pixels and mean in face-centre pixels."""
    d = img[..., :3].astype(np.float64)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    w = want / np.linalg.norm(want, axis=-1, keepdims=True)
    ang = np.arccos(np.clip((d * w).sum(-1), -1, 1))
    s = np.sort(np.abs(w), -1)
    a, b = s[..., 1] / s[..., 2], s[..., 0] / s[..., 2]
    local = (2.0 / n) * np.minimum(np.sqrt(1 + a * a), np.sqrt(1 + b * b)) / (1 + a * a + b * b)
    e = ang / local
    return float(e.mean()), float(e.max()), float((ang / (2.0 / n)).mean())


def timed(fn, repeats: int) -> tuple[float, float]:
    """(least, median) wall seconds of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times))


def best(fn, repeats: int) -> float:
    return timed(fn, repeats)[0]


def best_cpu(fn, repeats: int) -> float:
    """Least process CPU time (all threads) of one call: steadier than wall time on a shared machine."""
    out = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return min(out)


def copy_bandwidth(nbytes: int, repeats: int) -> float:
    a = np.ones(nbytes // 4, np.float32)
    b = np.empty_like(a)
    np.copyto(b, a)
    return 2 * a.nbytes / best(lambda: np.copyto(b, a), repeats)


def ffmpeg_v360(faces: dict[str, np.ndarray], width: int, repeats: int) -> float | None:
    """Seconds per frame of ffmpeg's v360 c6x1 → equirect on raw float frames, or None without ffmpeg."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        return None
    n = faces["f"].shape[0]
    # v360's c6x1 default order is r l u d f b; gbrpf32le planes
    strip = np.concatenate([faces[f] for f in ("r", "l", "t", "d", "f", "b")], axis=1)
    planes = np.stack([strip[..., 1], strip[..., 2], strip[..., 0]]).astype("<f4")
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "in.raw")
        planes.tofile(src)
        cmd = [exe, "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "gbrpf32le", "-s", f"{6 * n}x{n}", "-i", src,
               "-vf", f"v360=input=c6x1:output=e:w={width}:h={width // 2}:interp=linear", "-f", "rawvideo",
               "-pix_fmt", "gbrpf32le", os.path.join(tmp, "out.raw")]
        try:
            return best(lambda: subprocess.run(cmd, check=True), repeats)
        except subprocess.CalledProcessError:
            return None


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, few repeats")
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args(argv)
    n, width, size = (256, 1024, 512) if args.quick else (1024, 4096, 2048)
    reps = args.repeats or (3 if args.quick else 5)
    print(f"faces 6 x {n}^2 RGB float32 -> equirect {width}x{width // 2} and fisheye {size}^2; "
          f"{os.cpu_count()} CPUs, numba threads {numba.get_num_threads()}, best of {reps}")
    faces = scene(n)
    in_bytes = sum(f.nbytes for f in faces.values())
    bw = copy_bandwidth(max(in_bytes, 64 << 20), reps)
    print(f"numpy copy bandwidth: {bw / 1e9:.1f} GB/s (read + write)")

    rows = []
    # --- equirect ----------------------------------------------------------------------------
    t = time.perf_counter()
    m = equirect_remap(width, n)
    build = time.perf_counter() - t
    cube_to_equirect(faces, width)  # compile / warm
    ours, ours_med = timed(lambda: cube_to_equirect(faces, width), reps)
    buf = np.empty((width // 2, width, 3), np.float32)
    ours_buf, ours_buf_med = timed(lambda: cube_to_equirect(faces, width, out=buf), reps)
    cpu = best_cpu(lambda: cube_to_equirect(faces, width, out=buf), reps)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    one = best(lambda: cube_to_equirect(faces, width, out=buf), max(2, reps // 2))
    numba.set_num_threads(threads)
    out_bytes = buf.nbytes
    bound = (in_bytes + out_bytes) / bw
    err = angular_error(cube_to_equirect(faces, width), equirect_truth(width), n)
    print(f"\nequirect: remap built in {build:.2f} s ({m.nbytes / 1e6:.0f} MB, {len(m.ex_ptr) - 1} edge samples)")
    print(f"  ours            {ours * 1e3:8.1f} ms/frame, median {ours_med * 1e3:.1f}   "
          f"({ours_buf * 1e3:.1f} ms, median "
          f"{ours_buf_med * 1e3:.1f}, reusing the output buffer, "
          f"{one * 1e3:.1f} ms on 1 thread, {cpu * 1e3:.1f} ms of CPU)   error mean {err[0]:.4f} max {err[1]:.4f} local px, "
          f"mean {err[2]:.4f} centre px")
    rows.append(("equirect", ours, ours_buf, bound))
    try:
        import py360convert

        cube = {"F": faces["f"], "R": faces["r"], "B": faces["b"], "L": faces["l"], "U": faces["t"], "D": faces["d"]}
        p360 = best(lambda: py360convert.c2e(cube, width // 2, width, mode="bilinear", cube_format="dict"),
                    max(1, reps // 3))
        p360_cpu = best_cpu(lambda: py360convert.c2e(cube, width // 2, width, mode="bilinear", cube_format="dict"),
                            max(1, reps // 3))
        perr = angular_error(py360convert.c2e(cube, width // 2, width, mode="bilinear", cube_format="dict"),
                             equirect_truth(width), n)
        print(f"  py360convert    {p360 * 1e3:8.1f} ms/frame ({p360_cpu * 1e3:.1f} ms of CPU)   error mean {perr[0]:.4f} "
              f"max {perr[1]:.4f} local px, mean {perr[2]:.4f} centre px   -> ours is {p360 / ours:.1f}x faster "
              f"({p360_cpu / cpu:.1f}x less CPU)")
    except ImportError:
        print("  py360convert    not installed")
    ff = ffmpeg_v360(faces, width, max(1, reps // 2))
    print(f"  ffmpeg v360     {'not installed' if ff is None else f'{ff * 1e3:8.1f} ms/frame (incl. process start and file I/O)'}"
          + ("" if ff is None else f"   -> ours is {ff / ours:.1f}x faster"))
    print(f"  bandwidth bound {bound * 1e3:8.1f} ms/frame   (read {in_bytes / 1e6:.0f} MB + write {out_bytes / 1e6:.0f} MB)"
          f"   -> ours is {ours / bound:.1f}x the bound ({ours_buf / bound:.1f}x reusing the buffer)")

    # --- fisheye -----------------------------------------------------------------------------
    five = {f: faces[f] for f in "frblt"}
    t = time.perf_counter()
    fm = fisheye_remap(size, n, 180.0, 0.0, 1, tuple("frblt"))
    build = time.perf_counter() - t
    cube_to_fisheye(five, size, alpha=None)
    fish, fish_med = timed(lambda: cube_to_fisheye(five, size, alpha=None), reps)
    fbuf = np.empty((size, size, 3), np.float32)
    fish_buf, fish_buf_med = timed(lambda: cube_to_fisheye(five, size, alpha=None, out=fbuf), reps)
    fbound = (sum(f.nbytes for f in five.values()) + fbuf.nbytes) / bw
    want, inside = fisheye_truth(size)
    ferr = angular_error(cube_to_fisheye(five, size, alpha=None)[inside], want[inside], n)
    print(f"\nfisheye 180: remap built in {build:.2f} s ({fm.nbytes / 1e6:.0f} MB)")
    print(f"  ours            {fish * 1e3:8.1f} ms/frame, median {fish_med * 1e3:.1f}   "
          f"({fish_buf * 1e3:.1f} ms, median "
          f"{fish_buf_med * 1e3:.1f}, reusing the output buffer)"
          f"   error mean {ferr[0]:.4f} max {ferr[1]:.4f} local px")
    print(f"  bandwidth bound {fbound * 1e3:8.1f} ms/frame   -> ours is {fish / fbound:.1f}x the bound "
          f"({fish_buf / fbound:.1f}x reusing the buffer)")
    print("\nsummary: " + "; ".join(f"{k} {o * 1e3:.1f} ms ({o / b:.1f}x bound)" for k, o, _, b in rows)
          + f"; fisheye {fish * 1e3:.1f} ms ({fish / fbound:.1f}x bound)")


if __name__ == "__main__":
    main()
