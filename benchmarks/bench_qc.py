"""Benchmark the picture checks: QC statistics on 4096² EXR frames against the render time of a dome frame.

    python benchmarks/bench_qc.py            # 3 frames of 4096², the example dome job's frame 0 rendered twice
    python benchmarks/bench_qc.py --quick    # 2 frames of 2048², the dome frame rendered once

The issue's goal: QC costs under 5% of the render time of the example dome
job (examples/dome.yaml: a 1024² dome master from five 512² cube faces, 2
samples). The render time is measured here: the job's terrain task once (not
counted), then frame 0's five face renders and its assembly, as a worker runs
them (``farm.tasks.run``). The QC frames are that dome master scaled up to
4096² (so they hold a real picture, and compress as one) and written as
float EXR with alpha, the renderer's own format. For each frame:

- ``frame_stats`` alone, on pixels in memory: what a render or assemble task
  adds (it holds the image already);
- reading the EXR, then ``frame_stats``: what the qc task pays per frame;
- the qc task's whole ``sequence_checks`` per frame, seams included.

Each is printed as frames per second and as a share of the dome frame's
render time. Both sides use the same numba threads (``--threads``; default:
numba's, one per core).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from delivery.qc import QcSettings, frame_stats, inside_mask, layout_assembly, read_linear, sequence_checks  # noqa: E402
from projections.imageio import write_frame  # noqa: E402

EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "dome.yaml")


def render_dome_frame(out: str, repeat: int) -> tuple[tuple[float, float], str, dict]:
    """(wall, CPU) seconds to render frame 0 of the example dome job (best of ``repeat``), its dome master,
    its assembly's parameters."""
    from farm import load_spec
    from farm.tasks import run
    from jobs import plan

    spec = load_spec(EXAMPLE)
    graph = plan(spec)
    terrain = next(t for t in graph if t.kind == "terrain")
    run(terrain, out)
    faces = [t for t in graph if t.kind == "render" and t.frame == 0]
    assemble = next(t for t in graph if t.kind == "assemble" and t.frame == 0)
    import dataclasses

    assemble = dataclasses.replace(assemble, params={**assemble.params, "keep_inputs": True})

    def frame() -> None:
        for t in faces:
            run(t, out)
        run(assemble, out)

    return timed(frame, repeat), os.path.join(out, assemble.outputs[0]), dict(assemble.params["assembly"].params)


def timed(fn, repeat: int) -> tuple[float, float]:
    """Best (wall, CPU) seconds of ``repeat`` calls; CPU counts every thread of this process (numba's too)."""
    best = (float("inf"), float("inf"))
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 frames of 2048², the dome frame rendered once")
    ap.add_argument("--size", type=int, default=None, help="QC frame side (default 4096; 2048 with --quick)")
    ap.add_argument("--frames", type=int, default=None, help="QC frames (default 3; 2 with --quick)")
    ap.add_argument("--threads", type=int, default=None, help="numba threads for both render and QC")
    args = ap.parse_args(argv)
    import numba

    if args.threads:
        numba.set_num_threads(args.threads)
    size = args.size or (2048 if args.quick else 4096)
    count = args.frames or (2 if args.quick else 3)
    repeat = 1 if args.quick else 2
    with tempfile.TemporaryDirectory(prefix="bench-qc-") as tmp:
        render_s, master, assembly = render_dome_frame(os.path.join(tmp, "job"), repeat)
        print(f"example dome frame (examples/dome.yaml frame 0: 5 faces of 512², 2 samples, 1024² master): "
              f"{render_s[0]:.2f} s wall, {render_s[1]:.2f} s CPU, on {numba.get_num_threads()} numba thread(s)")
        px, meta = read_linear(master)
        k = size // px.shape[0]
        big = np.ascontiguousarray(np.kron(px, np.ones((k, k, 1), np.float32)))
        layout = {"kind": "fisheye", "aperture": assembly.get("aperture", 180.0), "tilt": assembly.get("tilt", 0.0)}
        a = layout_assembly(layout, big.shape[:2])
        mask = inside_mask(a, big.shape[:2])
        alpha = mask[..., None].astype(np.float32)
        paths = []
        for n in range(count):
            path = os.path.join(tmp, f"qc.{n:04d}.exr")
            write_frame(path, {"rgb": big * (1 + 0.01 * n), "alpha": alpha}, ("rgb", "alpha"),
                        {"tgs:assembly": "fisheye", "tgs:tilt": float(layout["tilt"]),
                         "tgs:aperture": float(layout["aperture"])}, premultiplied=True)
            paths.append(path)
        mb = os.path.getsize(paths[0]) / 1e6
        qc = QcSettings()
        frame_stats(big[:64, :64], qc, mask[:64, :64])  # compiled before timing
        sequence_checks(paths[:1], None, qc, layout)
        mem = timed(lambda: frame_stats(big, qc, mask), 3)
        read = [v / count for v in timed(lambda: [frame_stats(read_linear(p)[0], qc, mask) for p in paths], 1)]
        seq = [v / count for v in timed(lambda: sequence_checks(paths, None, qc, layout), 1)]
        print(f"QC frames: {count} x {size}² float EXR with alpha ({mb:.0f} MB each), tilt {layout['tilt']:g}")
        print(f"{'':42}{'frames/s':>10}{'wall s':>9}{'CPU s':>8}{'% of render (wall, CPU)':>26}")
        for name, (w, c) in (("frame_stats in memory (render/assemble)", mem), ("read EXR + frame_stats", read),
                             ("qc task: sequence_checks incl. seams", seq)):
            print(f"{name:42}{1 / w:10.2f}{w:9.3f}{c:8.3f}{100 * w / render_s[0]:15.2f}%{100 * c / render_s[1]:9.2f}%")
        print(f"ratio, stats in memory / dome frame render: {mem[0] / render_s[0]:.4f} wall, "
              f"{mem[1] / render_s[1]:.4f} CPU (goal < 0.05)")
        # the example job's own frames: what its QC costs beside its render
        small_mask = inside_mask(layout_assembly(layout, px.shape[:2]), px.shape[:2])
        own = timed(lambda: frame_stats(px, qc, small_mask), 5)
        own_seq = timed(lambda: sequence_checks([master] * 4, None, qc, layout), 2)
        own_seq = (own_seq[0] / 4, own_seq[1] / 4)
        print(f"the dome job's own {px.shape[1]}² frame: frame_stats {own[0] * 1e3:.1f} ms wall, {own[1] * 1e3:.1f} ms CPU "
              f"({100 * own[1] / render_s[1]:.2f}% of its render's CPU); the qc task per frame (read, stats, seams) "
              f"{own_seq[0]:.3f} s wall, {own_seq[1]:.3f} s CPU ({100 * own_seq[1] / render_s[1]:.2f}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
