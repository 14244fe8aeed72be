"""Farm overhead against bare dask, in one process on the same LocalCluster, and a 120,000-task job.

Each pair runs twice, alternating, and the best of each is shown (the machine is shared).

1. Per-task overhead: 2,000 trivial tasks (each writes a one-line file) through ``farm.execute``
   (window, commit records, journal, verification, checksums) against ``client.map`` of the same
   function (goal: farm ≤ 1.2× bare).
2. Parallel efficiency: 200 tasks of 0.2 s on 2 workers: ideal time / measured time (goal ≥ 95%).
3. Sharing: two jobs of 100 × 0.2 s on one scheduler, the second started 2 s after the first:
   when its first task finishes and how long each takes, against one alone.
4. Scale: ``farm run`` of a 20,000-frame × 6-face cube job at 4×4 pixels (120,001 tasks, builtin
   renderer) in a subprocess for ``--big-seconds``: planning and start-up time, tasks finished, the
   driver's peak memory, then Ctrl-C: the exit status and how long it took.

    python benchmarks/bench_farm.py [--quick] [--no-big] [--big-seconds 40]
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from distributed import wait  # noqa: E402

from farm import execute  # noqa: E402
from farm.cluster import open_client  # noqa: E402
from farm.tasks.probe import run_probe  # noqa: E402
from jobs.graph import Task, TaskGraph  # noqa: E402

BIG_SPEC = """\
name: big
output: out
frames: 0-19999
terrain:
  fbm: {seed: 2, size: 33, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [200, 200, 900], heading: 45, pitch: -20}
    - {frame: 19999, position: [800, 800, 800], heading: 60, pitch: -20}
view:
  cube: {face_size: 4}
render: {engine: builtin, format: png}
cluster:
  local: {workers: 2}
"""


def graph(n: int, seconds: float = 0.0) -> TaskGraph:
    return TaskGraph(tuple(Task(f"t.{i:05d}", "probe", i, {"seconds": seconds}, outputs=(f"o/{i:05d}.txt",))
                           for i in range(n)), name="bench")


def bare(client, g: TaskGraph, root: str) -> float:
    t0 = time.perf_counter()
    futs = client.map(run_probe, list(g.tasks), root=root, pure=False)
    wait(futs)
    assert all(f.status == "finished" for f in futs)
    del futs
    return time.perf_counter() - t0


def farm(client, g: TaskGraph, root: str) -> float:
    t0 = time.perf_counter()
    result = execute(g, root, client=client, progress=False)
    assert result.ok and len(result.done) == len(g)
    return time.perf_counter() - t0


def overhead(quick: bool) -> None:
    n_trivial, n_sleep = (500, 40) if quick else (2000, 200)
    # The farm's own LocalCluster settings (allowed-failures 0, its preload), for both.
    with open_client(None, workers=2, threads=1) as client:
        client.run(lambda: None)
        rows = []
        for label, n, secs in (("trivial", n_trivial, 0.0), ("0.2 s", n_sleep, 0.2)):
            g = graph(n, secs)
            times: dict[str, float] = {}
            # Alternating, twice, the best of each: the machine is shared and its load varies.
            for name, fn in (("bare dask", bare), ("farm", farm)) * 2:
                root = tempfile.mkdtemp(prefix=f"bench-{name.replace(' ', '')}-")
                try:
                    t = fn(client, g, root)
                    times[name] = min(t, times.get(name, t))
                finally:
                    shutil.rmtree(root, ignore_errors=True)
            rows.append((label, n, times))
    print(f"{'tasks':>10} {'n':>6} {'bare dask s':>12} {'farm s':>8} {'farm/bare':>10} {'per-task ms (farm)':>20}")
    for label, n, t in rows:
        print(f"{label:>10} {n:>6} {t['bare dask']:>12.2f} {t['farm']:>8.2f} {t['farm'] / t['bare dask']:>10.2f}"
              f" {1000 * t['farm'] / n:>20.2f}")
    _, n, t = rows[1]
    ideal = n * 0.2 / 2
    print(f"parallel efficiency, {n} tasks of 0.2 s on 2 workers: farm {ideal / t['farm']:.1%}, "
          f"bare dask {ideal / t['bare dask']:.1%} (ideal {ideal:.1f} s)")


def fair(n: int = 100, seconds: float = 0.2) -> None:
    """Two jobs on one scheduler: the second starts while the first has most of its work left."""
    import threading

    with open_client(None, workers=2, threads=1) as client:
        address = client.scheduler.address
        times: dict[str, tuple[float, float, float]] = {}  # job → (start, first completion, end)

        def job(name: str, delay: float, alone: bool = False) -> None:
            time.sleep(delay)
            root = tempfile.mkdtemp(prefix=f"bench-fair-{name}-")
            g = TaskGraph(graph(n, seconds).tasks, name=name)
            t0 = time.time()
            try:
                result = execute(g, root, scheduler=address, progress=False, notice=lambda m: None)
                assert result.ok
                from farm.journal import Journal
                from farm.layout import state_dir

                first = min(e.time for e in Journal(state_dir(root, name)).events() if e.name == "done")
                times[name] = (t0, first, time.time())
            finally:
                shutil.rmtree(root, ignore_errors=True)

        job("alone", 0.0)
        a = threading.Thread(target=job, args=("first", 0.0))
        b = threading.Thread(target=job, args=("second", 2.0))
        a.start(), b.start()
        a.join(), b.join()
    alone = times["alone"][2] - times["alone"][0]
    s0, s1, s2 = times["second"]
    f0, _, f2 = times["first"]
    print(f"two jobs of {n} × {seconds} s on one scheduler (2 workers), the second started 2 s after the first:")
    print(f"  alone {alone:.1f} s; together: first {f2 - f0:.1f} s, second {s2 - s0:.1f} s, "
          f"its first task done after {s1 - s0:.1f} s")


def big(seconds: float) -> None:
    """The 120,001-task job, run for ``seconds`` and interrupted, then resumed for as long and interrupted."""
    d = tempfile.mkdtemp(prefix="bench-big-")
    try:
        with open(os.path.join(d, "big.yaml"), "w") as fh:
            fh.write(BIG_SPEC)
        print("120,001-task job (20,000 frames × 6 faces at 4×4, builtin renderer, 2 workers), "
              f"run {seconds:.0f} s then Ctrl-C, twice:")
        for label in ("first run", "resumed"):
            _big_run(d, seconds, label)
    finally:
        shutil.rmtree(d, ignore_errors=True)


def _big_run(d: str, seconds: float, label: str) -> None:
    import psutil

    from farm.journal import Journal
    from farm.layout import state_dir

    sd = state_dir(os.path.join(d, "out"), "big")
    journal = os.path.join(sd, "journal.jsonl")
    skip = os.path.getsize(journal) if os.path.exists(journal) else 0
    t0 = time.time()
    proc = subprocess.Popen([sys.executable, "-m", "farm.cli", "run", "--no-progress", "big.yaml"], cwd=d,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    peak, first_submit = 0, None
    while time.time() - t0 < seconds and proc.poll() is None:
        try:
            peak = max(peak, ps.memory_info().rss)
        except psutil.Error:
            break
        if first_submit is None and os.path.exists(journal):
            with open(journal) as fh:
                fh.seek(skip)
                if '"submit"' in fh.read(1 << 16):
                    first_submit = time.time() - t0
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    sent = time.time()
    out, err = proc.communicate(timeout=120)
    took = time.time() - sent
    runs = [i for i, e in enumerate(Journal(sd).events()) if e.name == "run"]
    events = list(Journal(sd).events())[runs[-1]:] if runs else []
    done = [e for e in events if e.name == "done"]
    span = (done[-1].time - done[0].time) if len(done) > 1 else 0.0
    start = f"{first_submit:.1f} s" if first_submit else "none seen"
    rate = f", {len(done) / span:.0f} tasks/s once running" if span else ""
    print(f"  {label}: start-up until the first submission {start}; {len(done)} tasks finished{rate}; "
          f"driver peak RSS {peak / 2**20:.0f} MB; Ctrl-C: exit {proc.returncode} after {took:.1f} s")
    print(f"    {out.strip().splitlines()[-1] if out.strip() else ''}")
    if proc.returncode != 130:
        print(err[-2000:])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="500 trivial tasks, 40 sleeping tasks")
    ap.add_argument("--no-big", action="store_true", help="skip the 120,000-task job")
    ap.add_argument("--big-seconds", type=float, default=40.0, help="how long the 120,000-task job runs before Ctrl-C")
    args = ap.parse_args()
    overhead(args.quick)
    fair(40 if args.quick else 100)
    if not args.no_big:
        big(args.big_seconds)


if __name__ == "__main__":
    main()
