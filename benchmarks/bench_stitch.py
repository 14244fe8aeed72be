"""Cube faces → equirect panorama and → dome master: per-frame time, against py360convert, OpenCV, ffmpeg and memory bandwidth.

    python benchmarks/bench_stitch.py            # 6 × 1024² RGB float32 → 4096×2048 and → 2048²
    python benchmarks/bench_stitch.py --quick    # 6 × 256² → 1024×512 and → 512² (under a minute)
    pip install -e '.[bench]'                     # py360convert and OpenCV (opencv-python-headless)

Steady state: the remap is built once per geometry (its time is printed
apart) and each frame is then timed; the figure is the best of the repeats (the median
is printed beside it), as other processes share the machine. The faces hold the analytic scene of the
tests (each face pixel its own direction), so the same run measures angular
error: in local face pixels (the angle a face pixel spans where the sample
falls) and in face-centre pixels (2/N radians).

The peers, in the same run: py360convert's ``c2e`` (bilinear; with OpenCV installed it
samples with ``cv2.remap``, which is what ``pip install py360convert opencv-python-headless``
gives), ``cv2.remap`` itself on our own map (the strongest peer: OpenCV's SIMD kernel, the
faces stacked into one image) and ffmpeg's ``v360`` when it is on the PATH. Ratios are of
times measured in this run: on a shared machine compare those, not figures of different runs.
CPU times (all threads) are printed beside the wall times: steadier under load.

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
    """Seconds per frame of ffmpeg's v360 c6x1 → equirect on raw float frames (a process each, as a farm would
    run it: start-up and raw file I/O included), or None without ffmpeg."""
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


def cv2_maps(m, n: int):
    """Our equirect map as cv2.remap's (map_x, map_y) into the six faces stacked as one (6N, N) atlas.

    Samples whose taps cross a face edge (our tap lists) get the nearest in-face position: cv2
    cannot blend across faces, so this is the timing of its kernel, not an equal result at edges.
    """
    from projections.remap import OFFSET_MASK, SLOT_SHIFT

    b = m.base.astype(np.int64)
    slot, off = b >> SLOT_SHIFT, b & OFFSET_MASK
    row = slot * n + off // n + m.fy / 65536.0
    col = off % n + m.fx / 65536.0
    row[b < 0], col[b < 0] = 0, 0
    return col.reshape(m.shape).astype(np.float32), row.reshape(m.shape).astype(np.float32)


def child_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, few repeats")
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args(argv)
    n, width, size = (256, 1024, 512) if args.quick else (1024, 4096, 2048)
    reps = args.repeats or (3 if args.quick else 7)
    load0 = os.getloadavg()
    print(f"faces 6 x {n}^2 RGB float32 -> equirect {width}x{width // 2} and fisheye {size}^2; "
          f"{os.cpu_count()} CPUs, numba threads {numba.get_num_threads()}, best of {reps}; "
          f"load average {load0[0]:.1f} {load0[1]:.1f} {load0[2]:.1f} at the start")
    faces = scene(n)
    in_bytes = sum(f.nbytes for f in faces.values())
    bw = copy_bandwidth(max(in_bytes, 64 << 20), reps)
    print(f"numpy copy bandwidth: {bw / 1e9:.1f} GB/s (read + write)")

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
    print(f"  ours               {ours * 1e3:8.1f} ms/frame, median {ours_med * 1e3:.1f}; "
          f"{ours_buf * 1e3:.1f} ms (median {ours_buf_med * 1e3:.1f}) reusing the output buffer; "
          f"{one * 1e3:.1f} ms on 1 thread; {cpu * 1e3:.1f} ms of CPU\n"
          f"                     error mean {err[0]:.4f} max {err[1]:.4f} local px, mean {err[2]:.4f} centre px")
    peers = []  # (name, wall, cpu or None)
    try:
        import py360convert
        import py360convert.utils as p360u

        cube = {"F": faces["f"], "R": faces["r"], "B": faces["b"], "L": faces["l"], "U": faces["t"], "D": faces["d"]}
        c2e = lambda: py360convert.c2e(cube, width // 2, width, mode="bilinear", cube_format="dict")  # noqa: E731
        c2e()  # its sampler is cached per geometry, as our remap is
        engine = "OpenCV" if getattr(p360u, "cv2", None) is not None else "scipy, no OpenCV"
        p360 = best(c2e, max(2, reps // 2))
        p360_cpu = best_cpu(c2e, max(2, reps // 2))
        perr = angular_error(c2e(), equirect_truth(width), n)
        peers.append((f"py360convert ({engine})", p360, p360_cpu))
        print(f"  py360convert c2e   {p360 * 1e3:8.1f} ms/frame ({p360_cpu * 1e3:.1f} ms of CPU), {engine}   "
              f"error mean {perr[0]:.4f} max {perr[1]:.4f} local px")
    except ImportError:
        print("  py360convert       not installed (pip install 'tgs-farm[bench]')")
    try:
        import cv2

        mx, my = cv2_maps(m, n)
        atlas = np.concatenate([faces[f] for f in m.faces], 0)
        dst = np.empty_like(buf)
        remap = lambda: cv2.remap(atlas, mx, my, cv2.INTER_LINEAR, dst=dst)  # noqa: E731
        remap()
        cvt = best(remap, reps)
        cv_cpu = best_cpu(remap, reps)
        stack = best(lambda: np.concatenate([faces[f] for f in m.faces], 0), max(2, reps // 2))
        peers.append(("cv2.remap, our map", cvt, cv_cpu))
        print(f"  cv2.remap          {cvt * 1e3:8.1f} ms/frame ({cv_cpu * 1e3:.1f} ms of CPU) on our map into the faces "
              f"stacked as one image, reusing its output (stacking them: {stack * 1e3:.1f} ms more); "
              f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, bilinear at 1/32 px")
    except ImportError:
        print("  cv2.remap          OpenCV not installed (pip install opencv-python-headless)")
    c0 = child_cpu()
    ff = ffmpeg_v360(faces, width, max(2, reps // 2))
    if ff is None:
        print("  ffmpeg v360        not installed")
    else:
        ff_cpu = (child_cpu() - c0) / (max(2, reps // 2) + 0)
        peers.append(("ffmpeg v360", ff, ff_cpu))
        print(f"  ffmpeg v360        {ff * 1e3:8.1f} ms/frame (a process per frame: start, raw file in and out; "
              f"{ff_cpu * 1e3:.0f} ms of CPU on average)")
    print(f"  bandwidth bound    {bound * 1e3:8.1f} ms/frame   (read {in_bytes / 1e6:.0f} MB + write {out_bytes / 1e6:.0f} MB "
          f"at the copy bandwidth)")
    print("  ratios (same run): ours is "
          + "; ".join(f"{w / ours:.1f}x faster than {name} ({w / ours_buf:.1f}x reusing the buffer"
                      + (f", {c / cpu:.1f}x less CPU)" if c else ")") for name, w, c in peers)
          + f"; {ours / bound:.1f}x the bandwidth bound ({ours_buf / bound:.1f}x reusing the buffer)")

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
    print(f"  ours               {fish * 1e3:8.1f} ms/frame, median {fish_med * 1e3:.1f}; "
          f"{fish_buf * 1e3:.1f} ms (median {fish_buf_med * 1e3:.1f}) reusing the output buffer"
          f"   error mean {ferr[0]:.4f} max {ferr[1]:.4f} local px")
    print(f"  bandwidth bound    {fbound * 1e3:8.1f} ms/frame   -> ours is {fish / fbound:.1f}x the bound "
          f"({fish_buf / fbound:.1f}x reusing the buffer)")
    load1 = os.getloadavg()
    print(f"\nsummary: equirect {ours * 1e3:.1f} ms ({ours / bound:.1f}x bound); "
          + "; ".join(f"{name} {w * 1e3:.1f} ms ({w / ours:.1f}x ours)" for name, w, _ in peers)
          + f"; fisheye {fish * 1e3:.1f} ms ({fish / fbound:.1f}x bound); load average {load1[0]:.1f} at the end")


if __name__ == "__main__":
    main()
