"""Chunked HEVC encoding of dome masters against itself on one worker and against one ffmpeg process.

300 synthetic 2048² dome master PNGs (8-bit sRGB, black outside the circle) to HEVC Main10
(libx265, yuv420p10le, CRF 20, closed 1 s GOPs, BT.709 tags), side by side in one run:

1. chunked: ``delivery.encode_chunk`` per GOP-aligned chunk on a dask LocalCluster of 2 workers ×
   1 thread (x265 in one thread: ``pools=1:frame-threads=1``), then ``join_chunks`` (stream copy);
2. the same on 1 worker × 1 thread;
3. one ``ffmpeg`` process (the system's, when there is one) reading the same PNG sequence with the
   same codec settings and x265's own threading on every core; else PyAV in one process, threads left to
   x265 (shown too when ffmpeg is there: it is the same x265 build as the chunked encode).

Goals (issue 15): chunked 2×1 ≤ 0.6 × chunked 1×1, and no slower than the one ffmpeg process; the
joined file has exactly the frame count and timestamps of the one-process file. Timings are wall
clock, best of ``--repeat``, variants alternating (the machine is shared), with the CPU seconds each
spent (workers' and children's included) so that a run on a busy machine still shows the work.
Verification of the joined movie (``verify_movie``) is timed apart.

    python benchmarks/bench_delivery.py [--frames 300] [--size 2048] [--preset fast] [--chunk 30] [--repeat 1]
    python benchmarks/bench_delivery.py --frames 60 --size 512          # a quick run
"""
from __future__ import annotations

import argparse
import logging
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from fractions import Fraction

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from delivery import MovieDeliverable, encode_chunk, join_chunks, plan_chunks, verify_movie  # noqa: E402


def dome_frame(i: int, size: int, frames: int) -> np.ndarray:
    """A dome master: a sky gradient with drifting cloud bands and a horizon glow, black outside the circle."""
    y, x = (np.mgrid[0:size, 0:size].astype(np.float32) + 0.5) / size * 2 - 1
    r = np.hypot(x, y)
    theta = np.arctan2(y, x)
    t = i / max(frames, 1)
    clouds = 0.5 + 0.5 * np.sin(9 * r + 3 * np.sin(2 * theta + 6.28 * t) + 12 * t) * np.cos(5 * theta - 4 * t)
    sky = np.stack([0.10 + 0.50 * r ** 2, 0.20 + 0.40 * r, 0.55 + 0.35 * (1 - r)], -1)
    img = np.clip(sky * (0.75 + 0.25 * clouds[..., None]) + 0.15 * np.exp(-((r - 0.97) / 0.04) ** 2)[..., None], 0, 1)
    img[r > 1.0] = 0.0
    return img


def make_frames(folder: str, frames: int, size: int) -> str:
    """Write (or reuse) ``frames`` PNGs ``f00000.png``…; returns the printf pattern ffmpeg reads."""
    from projections.imageio import write_image

    os.makedirs(folder, exist_ok=True)
    for i in range(frames):
        path = os.path.join(folder, f"f{i:05d}.png")
        if not os.path.exists(path):
            write_image(path, dome_frame(i, size, frames), bits=8)
    return os.path.join(folder, "f%05d.png")


def timed_chunk(frames: list[str], out: str, movie: MovieDeliverable, first: int) -> tuple[str, float]:
    """``encode_chunk`` with one encoder thread, on a worker; (path, CPU seconds of the worker process)."""
    cpu = time.process_time()
    result = encode_chunk(frames, out, movie, first, threads=1)
    return result.path, time.process_time() - cpu


def warm_up() -> None:
    import av  # noqa: F401

    import delivery.movie  # noqa: F401
    import projections.imageio  # noqa: F401


def chunked(client, paths: list[str], movie: MovieDeliverable, work: str, out: str) -> tuple[float, float]:
    """Encode the chunks on the cluster (one thread each), join them here; (wall, CPU) seconds."""
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    chunks = plan_chunks(range(len(paths)), movie.chunk, movie.gop_frames())
    start, cpu = time.perf_counter(), time.process_time()
    futures = [client.submit(timed_chunk, [paths[i] for i in c.frames], os.path.join(work, movie.chunk_filename(c)),
                             movie, c.start, pure=False) for c in chunks]
    results = client.gather(futures)
    join_chunks([path for path, _ in results], out, movie)
    return time.perf_counter() - start, sum(c for _, c in results) + time.process_time() - cpu


def ffmpeg_one_process(pattern: str, movie: MovieDeliverable, out: str) -> tuple[float, float]:
    gop = movie.gop_frames()
    cmd = ["ffmpeg", "-v", "error", "-y", "-framerate", str(movie.rate()), "-i", pattern,
           "-c:v", "libx265", "-preset", movie.preset or movie.spec.preset, "-crf", str(movie.crf or movie.spec.crf),
           "-pix_fmt", movie.pixel_format(),
           "-x265-params", f"keyint={gop}:min-keyint={gop}:scenecut=0:open-gop=0:log-level=error",
           "-color_primaries", "bt709", "-color_trc", "iec61966-2-1", "-colorspace", "bt709", "-color_range", "tv",
           "-tag:v", "hvc1", out]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)


def pyav_one_process(paths: list[str], movie: MovieDeliverable, out: str) -> tuple[float, float]:
    """One process, one chunk, threads left to x265 (and swscale)."""
    start, cpu = time.perf_counter(), time.process_time()
    encode_chunk(paths, out + ".part.mp4", movie, 0, threads=0)  # every frame in one chunk
    join_chunks([out + ".part.mp4"], out, movie)
    return time.perf_counter() - start, time.process_time() - cpu


def timestamps(path: str) -> list[Fraction]:
    import av

    with av.open(path) as c:
        s = c.streams.video[0]
        return [Fraction(f.pts) * s.time_base for f in c.decode(s)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--preset", default="fast", help="x265 preset for every variant (default fast)")
    ap.add_argument("--crf", type=int, default=20)
    ap.add_argument("--chunk", type=int, default=30, help="frames per chunk (a multiple of the 30-frame GOP)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workdir", default=None, help="keep frames here between runs (default: a temporary folder)")
    args = ap.parse_args()

    from distributed import Client, LocalCluster

    import dask

    logging.getLogger("distributed").setLevel(logging.ERROR)
    # The workers' statistical profiler samples every thread's stack every 10 ms: not part of encoding.
    dask.config.set({"distributed.worker.profile.enabled": False})

    root = args.workdir or tempfile.mkdtemp(prefix="bench_delivery-")
    t0 = time.perf_counter()
    pattern = make_frames(os.path.join(root, f"frames_{args.size}_{args.frames}"), args.frames, args.size)
    paths = [pattern % i for i in range(args.frames)]
    print(f"{args.frames} dome masters {args.size}² ({time.perf_counter() - t0:.1f} s to make or find), "
          f"HEVC {args.preset} crf {args.crf}, chunks of {args.chunk}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f} before")
    movie = MovieDeliverable(name="bench", codec="hevc", fps=30, crf=args.crf, preset=args.preset, gop=30,
                             chunk=args.chunk, colour="srgb")
    problems = movie.validate() + movie.size_problems(args.size, args.size)
    if problems:
        sys.exit(f"bad settings: {problems}")
    have_ffmpeg = shutil.which("ffmpeg") is not None
    outs = {k: os.path.join(root, f"{k}.mp4") for k in ("two", "one", "ffmpeg", "pyav")}
    best: dict[str, float] = {}
    cpu: dict[str, float] = {}
    clusters = {}
    try:
        for workers in (2, 1):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
            client.run(warm_up)  # imports (PyAV, OpenImageIO) out of the timed runs
            clusters[workers] = (cluster, client)
        for _ in range(args.repeat):
            runs = [("two", lambda: chunked(clusters[2][1], paths, movie, os.path.join(root, "c2"), outs["two"])),
                    ("one", lambda: chunked(clusters[1][1], paths, movie, os.path.join(root, "c1"), outs["one"])),
                    ("pyav", lambda: pyav_one_process(paths, movie, outs["pyav"]))]
            if have_ffmpeg:
                runs.insert(2, ("ffmpeg", lambda: ffmpeg_one_process(pattern, movie, outs["ffmpeg"])))
            for name, run in runs:
                seconds, cpu_seconds = run()
                if seconds < best.get(name, float("inf")):
                    best[name], cpu[name] = seconds, cpu_seconds
                print(f"  {name:7s} {seconds:8.2f} s wall {cpu_seconds:8.2f} s CPU", flush=True)
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    print(f"load average {os.getloadavg()[0]:.1f} after (other processes share these cores)")
    peer = "ffmpeg" if have_ffmpeg else "pyav"
    fps = {k: args.frames / v for k, v in best.items()}
    names = {"two": "chunked, 2 workers × 1 thread", "one": "chunked, 1 worker × 1 thread",
             "ffmpeg": f"one ffmpeg process (x265 threads)", "pyav": "one PyAV process (x265 threads)"}
    for key in ("two", "one", "ffmpeg", "pyav"):
        if key in best:
            print(f"{names[key]:34s} {best[key]:8.2f} s  {fps[key]:6.2f} frames/s  {cpu[key]:8.2f} CPU-s")
    print(f"ratio 2×1 / 1×1   = {best['two'] / best['one']:.2f}  (goal <= 0.6)")
    print(f"ratio 2×1 / {peer:6s} = {best['two'] / best[peer]:.2f}  (goal <= 1.0)")
    if have_ffmpeg:
        print(f"ratio 2×1 / pyav   = {best['two'] / best['pyav']:.2f}")
    t = time.perf_counter()
    report = verify_movie(outs["two"], paths, movie)
    print(f"verify joined movie: {'ok' if report.ok else report.problems} in {time.perf_counter() - t:.1f} s "
          f"(PSNR min {min(v for _, v in report.psnr):.1f} dB over {len(report.psnr)} frames)")
    joined, reference = timestamps(outs["two"]), timestamps(outs[peer])
    same = joined == reference
    print(f"joined vs {peer}: {len(joined)} / {len(reference)} frames, timestamps {'identical' if same else 'DIFFER'}")
    if not args.workdir:
        shutil.rmtree(root, ignore_errors=True)
    if not same or not report.ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
