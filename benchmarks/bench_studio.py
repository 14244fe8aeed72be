"""The studio's answer time: mouse-up → the new picture, for a 257² terrain seen at 960×540 (goal ≤ 1.5 s on 2 cores).

1. Over HTTP (the page's own requests, no browser), per stroke mode: POST /api/stroke (resolve the
   stroke, render the half-size quick view) and GET it — the first picture — then GET /api/view.png
   (the full 960×540 render) — the full picture; with the server's own breakdown.
2. In headless Chromium (when the system ``chromium`` is there): a stroke drawn with the mouse, from
   releasing the button until the page shows the quick view (``data-quick``) and the full view and
   map (``data-updates``).

"CPU s" is the process's CPU time per stroke (all threads, server and client): on a machine shared
with other work the wall times grow, while CPU s / threads is what two free cores would take.

The kernels run on ``--threads`` numba threads (2: the goal's two cores). Every stroke is drawn over
the terrain the previous ones left, as a user draws. The first view is timed apart (numba loads its
cached kernels then).

    python benchmarks/bench_studio.py [--strokes 6] [--threads 2] [--no-browser]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
import urllib.error
import urllib.request


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--strokes", type=int, default=6, help="strokes per mode (default 6)")
    p.add_argument("--threads", type=int, default=2, help="numba threads (default 2)")
    p.add_argument("--size", type=int, default=257, help="terrain grid points each way (default 257)")
    p.add_argument("--no-browser", action="store_true", help="skip the Chromium measurement")
    return p.parse_args()


ARGS = _args()
os.environ["NUMBA_NUM_THREADS"] = str(ARGS.threads)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from studio.server import Server  # noqa: E402
from studio.session import Session  # noqa: E402

W, H = 960, 540


def strokes(mode: str, n: int) -> list[list[list[float]]]:
    """n strokes of a mode across the view, shifted a little each time (each drawn over the last)."""
    out = []
    for i in range(n):
        dx = 120.0 * (i / max(n - 1, 1) - 0.5)  # within ±60 px: every stroke starts inside the view
        if mode in ("mountain", "valley"):
            base, top = (330.0, 200.0) if mode == "mountain" else (330.0, 420.0)
            pts = [[200 + dx + 560 * t, base + (top - base) * (1 - abs(2 * t - 1)) ** 0.7] for t in
                   [k / 40 for k in range(41)]]
        else:  # laid on the ground in the lower half of the view
            pts = [[140 + dx + 680 * t, 470 - 40 * t + 15 * ((t * 7) % 1)] for t in [k / 60 for k in range(61)]]
        out.append(pts)
    return out


def post(srv: Server, path: str, body: dict) -> dict:
    req = urllib.request.Request(srv.base + path, json.dumps(body).encode(),
                                 {"Content-Type": "application/json", "X-Studio-Token": srv.token})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def get(srv: Server, path: str) -> bytes:
    req = urllib.request.Request(srv.base + path, headers={"X-Studio-Token": srv.token})
    with urllib.request.urlopen(req, timeout=120) as r:
        return r.read()


def over_http(srv: Server, n: int) -> None:
    print(f"1. over HTTP, {W}x{H} view of a {ARGS.size}² terrain, {ARGS.threads} numba threads "
          f"(medians over {n} strokes; max in brackets)")
    print(f"   {'mode':9s} {'first picture s':>16s} {'full picture s':>15s} {'CPU s':>6s}   {'resolve':>7s} "
          f"{'quick':>6s} {'render':>6s} {'encode':>6s}")
    for mode in ("mountain", "valley", "river", "smooth"):
        first, full, parts, cpu = [], [], [], []
        for pts in strokes(mode, n):
            c0 = time.process_time()
            t0 = time.perf_counter()
            try:
                doc = post(srv, "/api/stroke", {"mode": mode, "points": pts})
            except urllib.error.HTTPError as exc:
                print(f"   {mode}: {json.loads(exc.read()).get('error')}")
                continue
            get(srv, f"/api/view.png?rev={doc['revision']}&scale=2")
            first.append(time.perf_counter() - t0)
            get(srv, f"/api/view.png?rev={doc['revision']}")
            full.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            t = srv.timings
            parts.append((t["resolve_s"], t["render_2_s"], t["render_s"], t["encode_s"]))
        if first:
            med = [statistics.median(p[i] for p in parts) for i in range(4)]
            print(f"   {mode:9s} {statistics.median(first):9.3f} ({max(first):.2f}) {statistics.median(full):8.3f} "
                  f"({max(full):.2f}) {statistics.median(cpu):6.3f}   {med[0]:7.3f} {med[1]:6.3f} {med[2]:6.3f} "
                  f"{med[3]:6.3f}")


def in_browser(srv: Server, n: int) -> None:
    from playwright.sync_api import sync_playwright

    print("2. headless Chromium: mouse-up → the new view and map shown")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
        page = b.new_page(viewport={"width": 1500, "height": 900})
        page.goto(srv.url)
        page.wait_for_selector('body[data-updates="1"]', timeout=30_000)
        box = page.locator("#ink").bounding_box()
        for mode in ("mountain", "river"):
            page.click(f'#modes button[data-mode="{mode}"]')
            times = []
            for pts in strokes(mode, n):
                before = int(page.evaluate("document.body.dataset.updates"))
                errors = int(page.evaluate("document.body.dataset.errors || 0"))
                page.mouse.move(box["x"] + pts[0][0], box["y"] + pts[0][1])
                page.mouse.down()
                for x, y in pts[1:]:
                    page.mouse.move(box["x"] + x, box["y"] + y)
                t0 = time.perf_counter()
                page.mouse.up()
                page.wait_for_function("document.body.dataset.quick === String(Number("
                                       "document.body.dataset.revision) + 1) || "
                                       f"Number(document.body.dataset.updates) > {before} || "
                                       f"Number(document.body.dataset.errors || 0) > {errors}", timeout=30_000)
                t1 = time.perf_counter()
                if int(page.evaluate("document.body.dataset.errors || 0")) > errors:
                    print(f"   {mode}: {page.inner_text('#messages').splitlines()[0]}")
                    continue
                page.wait_for_function(f"Number(document.body.dataset.updates) > {before}", timeout=30_000)
                times.append((t1 - t0, time.perf_counter() - t0))
            q, f = [t[0] for t in times], [t[1] for t in times]
            print(f"   {mode:9s} first picture {statistics.median(q):.3f} s (max {max(q):.2f}), full picture "
                  f"{statistics.median(f):.3f} s (max {max(f):.2f}) over {len(times)} strokes")
        b.close()


def main() -> None:
    folder = tempfile.mkdtemp(prefix="bench-studio-")
    session = Session.fbm(7, size=ARGS.size, cell=30.0, height=400.0, view=(W, H))
    srv = Server(session, folder).start_in_thread()
    try:
        t0 = time.perf_counter()
        get(srv, "/api/view.png")
        print(f"first view (kernels loaded from numba's cache, or compiled): {time.perf_counter() - t0:.2f} s; "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        over_http(srv, ARGS.strokes)
        post(srv, "/api/clear", {})
        if not ARGS.no_browser and shutil.which("chromium"):
            in_browser(srv, ARGS.strokes)
    finally:
        srv.stop()
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
