"""Farm overhead against bare dask, in one process on the same LocalCluster.

1. Per-task overhead: 2,000 trivial tasks (each writes a one-line file) through ``farm.execute``
   (journal, verification, checksums, resume bookkeeping) against ``client.map`` of the same function.
2. Parallel efficiency: 200 tasks of 0.2 s on 2 workers: ideal time / measured time.

    python benchmarks/bench_farm.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from distributed import Client, LocalCluster, wait  # noqa: E402

from farm import execute  # noqa: E402
from farm.tasks.probe import run_probe  # noqa: E402
from jobs.graph import Task, TaskGraph  # noqa: E402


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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="500 trivial tasks, 40 sleeping tasks")
    args = ap.parse_args()
    n_trivial, n_sleep = (500, 40) if args.quick else (2000, 200)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, Client(lc) as client:
        client.run(lambda: None)
        rows = []
        for label, n, secs in (("trivial", n_trivial, 0.0), ("0.2 s", n_sleep, 0.2)):
            g = graph(n, secs)
            times = {}
            for name, fn in (("bare dask", bare), ("farm", farm)):
                root = tempfile.mkdtemp(prefix=f"bench-{name.replace(' ', '')}-")
                try:
                    times[name] = fn(client, g, root)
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


if __name__ == "__main__":
    main()
