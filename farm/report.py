"""``farm report``: one self-contained HTML page about a job, from its journal and its files.

The page has the summary of ``farm.status``, a thumbnail of every finished
final frame, the failures with their logs, and one timeline per run (inline
SVG: a row per worker, a bar per finished task, coloured by kind, with the
task in its tooltip), the picture checks (each QC report's numbers and each
frame's journaled statistics) and a viewer (``farm/viewer/``): a dome master
sequence on a virtual dome from an audience seat, a panorama to look around
in, a stereo pair as anaglyph or side by side, with play, pause and scrub.
It needs nothing but a browser: no network, no files beside it.

The viewer's frames are downscaled JPEGs (cached in ``OUTPUT/.farm/<job>/viewer/``) embedded as data URLs (``viewer_size``
pixels on the longer side, at most ``viewer_frames`` of them, evenly spaced):
the viewer reads their pixels back from a canvas to remap them, which a
browser allows from ``file://`` only for data URLs (a relative file would taint
the canvas), and the page stays one file. At 512² a dome frame is about 50 kB,
so the default 72 frames add a few megabytes.

Thumbnails are PNGs made by ``projections.imageio`` (the one image I/O module)
and cached in the job's state folder (``OUTPUT/.farm/<job>/thumbs/``) under a key of the frame's path, size,
mtime and the thumbnail size, so a report during a long job decodes only the
new frames. They are embedded as data URIs by default, so the page can be
moved, mailed or kept as a CI artifact without broken links; ``link=True``
refers to the cache instead, for jobs of thousands of frames.

Example
-------
>>> info = write_report("renders/flight")          # doctest: +SKIP
>>> info.path, info.thumbnails                     # doctest: +SKIP
('renders/flight/report.html', 48)
"""
from __future__ import annotations

import base64
import hashlib
import html
import math
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from projections.errors import ImageIOError
from projections.files import atomic_write_text
from projections.imageio import image_spec, linear_to_srgb, read_image, srgb_to_linear, write_image

from .errors import FarmError
from .layout import state_dir
from .status import STATES, Execution, JobStatus, _natural, format_status, job_status
from .tasks.paths import output_path
from projections.imageio import is_image_path

__all__ = ["write_report", "render_report", "thumbnail", "ReportInfo", "Thumb", "KIND_COLOURS", "THUMBS_DIR",
           "ViewerData", "viewer_data", "viewer_html", "VIEWER_SIZE", "VIEWER_FRAMES"]

#: The viewer's frames: longer side in pixels, and how many at most.
VIEWER_SIZE, VIEWER_FRAMES = 512, 72

THUMBS_DIR = "thumbs"
VIEWER_DIR = "viewer"  # the viewer's JPEGs, cached as the thumbnails are
LOG_TAIL = 64 * 1024  # bytes of each log shown: the end, where the error is
KIND_COLOURS = {"terrain": "#a0522d", "render": "#2f7ebc", "assemble": "#2ca25f"}
_MORE_COLOURS = ("#9467bd", "#e6850e", "#17becf", "#d62728", "#7f7f7f", "#bcbd22")
_LINEAR_SUFFIXES = (".exr", ".hdr")
_THUMB_VERSION = 1  # part of the cache key: bump when thumbnail() changes


@dataclass(frozen=True)
class Thumb:
    """One cell of the frame grid: ``src`` (a data URI or a relative path) or, when None, ``note`` says why."""

    frame: int | None
    path: str
    src: str | None = None
    note: str = ""
    width: int = 0
    height: int = 0


@dataclass(frozen=True)
class ReportInfo:
    """What ``write_report`` wrote: the page, how many thumbnails, frames that would not show, failures."""

    path: str
    thumbnails: int
    unreadable: tuple[str, ...]
    failures: int
    bars: int


def thumbnail(path: str, size: int = 160) -> np.ndarray:
    """An sRGB (h, w, 3) float image in 0..1 whose longer side is at most ``size``.

    Averages ``k × k`` blocks in linear light (edges padded by repetition);
    float EXR is tone-mapped by clamping to 0..1, then the sRGB transfer;
    integer formats are taken as sRGB-encoded. Grey images become grey RGB.

    Example
    -------
    >>> thumbnail("renders/flight/flight.0000.exr", 160).shape   # doctest: +SKIP
    (107, 160, 3)
    """
    image = read_image(path)
    px = image.pixels
    names = [c.upper() for c in image.channels]
    if all(c in names for c in "RGB"):
        rgb = px[..., [names.index(c) for c in "RGB"]]
    else:
        first = names.index("Y") if "Y" in names else 0
        rgb = np.repeat(px[..., first : first + 1], 3, axis=2)
    rgb = np.nan_to_num(rgb.astype(np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    linear = path.lower().endswith(_LINEAR_SUFFIXES)
    rgb = np.clip(rgb, 0.0, 1.0) if linear else srgb_to_linear(np.clip(rgb, 0.0, 1.0))
    h, w = rgb.shape[:2]
    k = max(1, math.ceil(max(h, w) / max(1, size)))
    if k > 1:
        H, W = -(-h // k) * k, -(-w // k) * k
        rgb = np.pad(rgb, ((0, H - h), (0, W - w), (0, 0)), mode="edge")
        rgb = rgb.reshape(H // k, k, W // k, k, 3).mean(axis=(1, 3))
    return linear_to_srgb(rgb)


def write_report(root: str, path: str | None = None, *, size: int = 160, link: bool = False,
                 now: float | None = None, job: str | None = None, viewer: bool = True,
                 viewer_size: int = VIEWER_SIZE, viewer_frames: int = VIEWER_FRAMES, fps: float = 12.0) -> ReportInfo:
    """Write the report of the job in ``root`` to ``path`` (default ``root/report.html``), atomically.

    Example
    -------
    >>> write_report("renders/flight").thumbnails      # doctest: +SKIP
    48
    """
    st = job_status(root, now=now, job=job)
    path = os.path.abspath(path or os.path.join(st.root, "report.html"))
    thumbs, unreadable = _thumbnails(st, size, link, os.path.dirname(path))
    qc = _qc_section(st)
    view = viewer_data(st, viewer_size, viewer_frames, fps) if viewer else None
    page = render_report(st, thumbs, size, viewer=view, qc=qc)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    atomic_write_text(path, page)
    return ReportInfo(path, sum(1 for t in thumbs if t.src), tuple(unreadable), len(st.failures), len(st.executions))


# -- thumbnails -----------------------------------------------------------------------------------
#: The tasks whose outputs are a job's frames (renders and their assemblies; not terrain, checks or deliverables).
_FRAME_KINDS = ("render", "assemble")


def _final_outputs(st: JobStatus) -> list[tuple[int | None, str]]:
    out = []
    for t in st.tasks:
        if t.state != "done" or t.intermediate or t.kind not in _FRAME_KINDS:
            continue  # a delivered image sequence holds the frames again: they are not more frames
        for o in t.outputs:
            if is_image_path(o.path):
                out.append((t.frame, o.path))
    return sorted(out, key=lambda fp: (fp[0] is None, fp[0] or 0, fp[1]))


def _thumbnails(st: JobStatus, size: int, link: bool, page_dir: str):
    """A ``Thumb`` per final output, and the paths that would not show."""
    cache = os.path.join(state_dir(st.root, st.namespace), THUMBS_DIR)
    scratch = None
    if not link and not _writable(cache):  # someone else's job: make the thumbnails in a temporary folder
        scratch = tempfile.TemporaryDirectory(prefix="farm-thumbs-")
        cache = scratch.name
    try:
        return _make_thumbnails(st, size, link, page_dir, cache, prune=scratch is None)
    finally:
        if scratch is not None:
            scratch.cleanup()


def _writable(directory: str) -> bool:
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError:
        return False
    return os.access(directory, os.W_OK | os.X_OK)


def _make_thumbnails(st: JobStatus, size: int, link: bool, page_dir: str, cache: str, prune: bool):
    used: set[str] = set()
    out, unreadable = [], []
    for frame, rel in _final_outputs(st):
        try:
            full = output_path(st.root, rel)
            stat = os.stat(full)
        except (OSError, FarmError) as exc:  # FarmError: a journaled path that leaves OUTPUT
            out.append(Thumb(frame, rel, note="missing" if isinstance(exc, FileNotFoundError) else str(exc)))
            unreadable.append(rel)
            continue
        key = f"{_THUMB_VERSION}\0{rel}\0{stat.st_size}\0{stat.st_mtime_ns}\0{size}"
        key = hashlib.sha256(key.encode()).hexdigest()[:24]
        thumb = os.path.join(cache, f"{key}.png")
        used.add(os.path.basename(thumb))
        try:
            if not os.path.exists(thumb):
                write_image(thumb, thumbnail(full, size), ("R", "G", "B"), bits=8)
            w, h, _ = image_spec(thumb)
            if link:
                src = os.path.relpath(thumb, page_dir).replace(os.sep, "/")
            else:
                with open(thumb, "rb") as fh:
                    src = "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")
        except (ImageIOError, OSError) as exc:
            out.append(Thumb(frame, rel, note=getattr(exc, "message", None) or str(exc)))
            unreadable.append(rel)
            continue
        out.append(Thumb(frame, rel, src, "", w, h))
    if prune:
        _prune(cache, used)
    return out, unreadable


def _prune(cache: str, used: set[str], suffix: str = ".png") -> None:
    # Thumbnails of frames since re-rendered (or gone) are no longer referenced.
    try:
        names = os.listdir(cache)
    except FileNotFoundError:
        return
    for name in names:
        if name.endswith(suffix) and name not in used:
            try:
                os.unlink(os.path.join(cache, name))
            except FileNotFoundError:
                pass


# -- the page ---------------------------------------------------------------------------------------
_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222;background:#fafafa}
h1{font-size:22px;margin:0 0 4px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ddd}
table{border-collapse:collapse}td,th{padding:2px 10px;text-align:right}th{text-align:left}
td:first-child{text-align:left}.muted{color:#777}
pre.summary{background:#fff;border:1px solid #ddd;padding:8px;white-space:pre-wrap}
.grid{display:flex;flex-wrap:wrap;gap:10px}
figure{margin:0;background:#fff;border:1px solid #ddd;padding:4px;text-align:center}
figure img{display:block;margin:auto}
img.up{image-rendering:pixelated}
figcaption{font-size:11px;color:#555}
.missing{width:160px;height:90px;display:flex;align-items:center;justify-content:center;background:#fee;color:#900}
.failure{background:#fff;border:1px solid #e99;margin:8px 0;padding:6px 10px}
.failure pre{max-height:420px;overflow:auto;background:#f6f6f6;padding:6px;font-size:12px;white-space:pre-wrap}
.retried td{text-align:left}.retried{margin:8px 0}
.swatch{display:inline-block;width:12px;height:12px;margin:0 4px 0 12px;vertical-align:middle}
svg text{font:11px system-ui,sans-serif;fill:#333}
"""


def render_report(st: JobStatus, thumbs: list[Thumb], size: int = 160, *, viewer: "ViewerData | None" = None,
                  qc: str = "") -> str:
    """The HTML page (a string) for ``st`` and its thumbnails, shown ``size`` pixels on the longer side."""
    e = html.escape
    title = f"farm report: {st.name}"
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(title)}</title><style>{_CSS}{_viewer_asset('viewer.css') if viewer else ''}</style></head><body>",
        f"<h1>{e(title)}</h1>",
        f'<p class="muted">{e(st.root)} · written {e(time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(st.now)))}</p>',
        '<h2 id="summary">Summary</h2>', _summary_table(st),
        f'<pre class="summary">{e(format_status(st))}</pre>',
        f'<h2 id="frames">Frames ({sum(1 for t in thumbs if t.src)} finished)</h2>', _grid(thumbs, size),
        *((f'<h2 id="viewer">Viewer ({e(viewer.describe())})</h2>', viewer_html(viewer)) if viewer else ()),
        *((f'<h2 id="qc">Picture checks</h2>', qc) if qc else ()),
        f'<h2 id="failures">Failures ({len(st.failures)})</h2>', _failures(st), _retried(st),
        '<h2 id="timeline">Timeline</h2>', _timelines(st),
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


def _summary_table(st: JobStatus) -> str:
    head = "".join(f"<th>{s}</th>" for s in STATES)
    rows = [f"<tr><th>kind</th>{head}<th>total</th></tr>"]
    for kind, n in list(st.by_kind.items()) + [("all", st.counts)]:
        cells = "".join(f"<td>{n[s]}</td>" for s in STATES)
        total = st.total if kind == "all" else sum(n.values())
        rows.append(f"<tr><td>{html.escape(kind)}</td>{cells}<td>{total}</td></tr>")
    return '<table class="counts">' + "".join(rows) + "</table>"


def _grid(thumbs: list[Thumb], size: int) -> str:
    if not thumbs:
        return '<p class="muted">no finished frames yet</p>'
    e = html.escape
    cells = []
    for t in thumbs:
        label = f"frame {t.frame}" if t.frame is not None else t.path
        caption = f"<figcaption>{e(label)} · {e(t.path)}</figcaption>"
        if t.src:
            scale = size / max(t.width, t.height, 1)  # small frames are shown enlarged, pixel for pixel
            dims = f'width="{round(t.width * scale)}" height="{round(t.height * scale)}"'
            cls = "thumb up" if scale > 1.01 else "thumb"
            cells.append(f'<figure><img class="{cls}" src="{e(t.src)}" {dims} alt="{e(label)}" '
                         f'title="{e(t.path)}">{caption}</figure>')
        else:
            cells.append(f'<figure><div class="missing" title="{e(t.note)}">{e(t.note)}</div>{caption}</figure>')
    return '<div class="grid">' + "".join(cells) + "</div>"


def _tail(path: str | None) -> str:
    if not path:
        return ""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - LOG_TAIL))
            text = fh.read().decode("utf-8", errors="replace")
    except OSError as exc:
        return f"(cannot read {path}: {exc.strerror})"
    return (f"… (last {LOG_TAIL // 1024} KiB of {size} bytes)\n" if size > LOG_TAIL else "") + text


def _failures(st: JobStatus) -> str:
    if not st.failures:
        return '<p class="muted">none</p>'
    e = html.escape
    out = []
    for f in st.failures:
        block = [f'<div class="failure" id="fail-{e(f.task)}"><b>{e(f.task)}</b> '
                 f'<span class="muted">({e(f.kind)}, attempt {f.attempts})</span><br><code>{e(f.error)}</code>']
        for label, log in (("log", f.log), ("renderer log", f.render_log)):
            if log:
                block.append(f'<p class="muted">{label}: {e(log)}</p><pre class="log">{e(_tail(log))}</pre>')
        if not f.log and not f.render_log:
            block.append('<p class="muted">no log file</p>')
        out.append("".join(block) + "</div>")
    return "".join(out)


def _retried(st: JobStatus) -> str:
    """Attempts that failed and were tried again: a worker failing many tasks shows here first."""
    retried = [f for f in st.failed_events if not f.final]
    if not retried:
        return ""
    e = html.escape
    per_worker: dict[str, int] = {}
    for f in retried:
        per_worker[f.worker or "unknown"] = per_worker.get(f.worker or "unknown", 0) + 1
    workers = ", ".join(f"{e(w)}: {n}" for w, n in sorted(per_worker.items(), key=lambda wn: -wn[1]))
    rows = "".join(f"<tr><td>{e(f.task)}</td><td>{e(f.worker or 'unknown')}</td><td>{e(_first(f.error))}</td></tr>"
                   for f in retried)
    return (f'<details class="retried"><summary>{len(retried)} failed attempts were retried (by worker: {workers})'
            f'</summary><table><tr><th>task</th><th>worker</th><th>error</th></tr>{rows}</table></details>')


def _first(text: str) -> str:
    return (text.strip().splitlines() or [""])[0]


def _colours(st: JobStatus) -> dict[str, str]:
    colours, extra = {}, iter(_MORE_COLOURS * 4)
    for kind in list(st.by_kind) + sorted({x.kind for x in st.executions}):
        if kind not in colours:
            colours[kind] = KIND_COLOURS.get(kind) or next(extra, "#555555")
    return colours


def _timelines(st: JobStatus) -> str:
    marks = [f for f in st.failed_events if f.worker]
    if not st.executions and not marks:
        return '<p class="muted">no finished tasks yet</p>'
    colours = _colours(st)
    legend = "".join(f'<span class="swatch" style="background:{c}"></span>{html.escape(k)}' for k, c in colours.items()
                     if any(x.kind == k for x in st.executions))
    if marks:
        legend += '<span style="color:#d00;font-weight:bold;margin:0 4px 0 12px">&#x2715;</span>failed attempt'
    out = [f"<p>{legend}</p>"]
    for run in sorted({x.run for x in st.executions} | {f.run for f in marks}):
        bars = [x for x in st.executions if x.run == run]
        fails = [f for f in marks if f.run == run]
        first = min([x.start for x in bars] + [f.time for f in fails])
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(first))
        extra = f", {len(fails)} failed attempts" if fails else ""
        out.append(f"<h3>run {run + 1} · {when} · {len(bars)} tasks{extra}</h3>")
        out.append(_svg(bars, fails, colours))
    return "".join(out)


def _svg(bars: list[Execution], fails: list, colours: dict[str, str], width: int = 1100) -> str:
    """One row per worker, one <rect> per finished task (the only rects), a red cross per failed attempt."""
    e = html.escape
    workers = sorted({x.worker or "unknown" for x in bars} | {f.worker for f in fails}, key=_natural)
    row, bar_h, left, top = 22, 16, 230, 8
    t0 = min([x.start for x in bars] + [f.time for f in fails])
    span = max(max([x.end for x in bars] + [f.time for f in fails]) - t0, 1e-3)
    plot = width - left - 20
    height = top + row * len(workers) + 28
    scale = plot / span
    out = [f'<svg class="timeline" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" role="img">']
    for i, w in enumerate(workers):
        y = top + i * row
        out.append(f'<text x="{left - 8}" y="{y + bar_h - 3}" text-anchor="end">{e(w)}</text>')
        out.append(f'<line x1="{left}" x2="{left + plot}" y1="{y + row - 3}" y2="{y + row - 3}" stroke="#eee"/>')
    axis_y = top + row * len(workers)
    step = _tick(span)
    for k in range(int(span / step) + 1):
        x = left + k * step * scale
        out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{top}" y2="{axis_y}" stroke="#ddd"/>')
        out.append(f'<text x="{x:.1f}" y="{axis_y + 14}" text-anchor="middle">{_fmt_tick(k * step)}</text>')
    for x in sorted(bars, key=lambda b: b.start):
        y = top + workers.index(x.worker or "unknown") * row
        bx = left + (x.start - t0) * scale
        bw = max(1.0, x.seconds * scale)
        tip = f"{x.task} · {x.kind}" + (f" · frame {x.frame}" if x.frame is not None else "") + \
              f" · {x.worker or 'unknown'} · {x.seconds:.2f} s from +{x.start - t0:.2f} s"
        out.append(f'<rect class="task {e(x.kind)}" x="{bx:.2f}" y="{y}" width="{bw:.2f}" height="{bar_h}" '
                   f'fill="{colours.get(x.kind, "#555")}" stroke="#fff" stroke-width="0.5" data-task="{e(x.task)}">'
                   f"<title>{e(tip)}</title></rect>")
    for f in fails:
        cx, cy, r = left + (f.time - t0) * scale, top + workers.index(f.worker) * row + bar_h / 2, 4
        tip = f"{f.task} failed on {f.worker} at +{f.time - t0:.2f} s{'' if f.final else ' (retried)'}: {f.error}"
        out.append(f'<path class="failed-attempt" d="M{cx - r:.1f},{cy - r:.1f}L{cx + r:.1f},{cy + r:.1f}'
                   f'M{cx - r:.1f},{cy + r:.1f}L{cx + r:.1f},{cy - r:.1f}" stroke="#d00" stroke-width="2.5">'
                   f"<title>{e(tip)}</title></path>")
    out.append(f'<text x="{left + plot}" y="{axis_y + 26}" text-anchor="end">seconds</text></svg>')
    return "".join(out)


def _tick(span: float) -> float:
    """A 1-2-5 step giving about 10 ticks over ``span``."""
    raw = span / 10
    mag = 10 ** math.floor(math.log10(raw))
    return next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)


def _fmt_tick(t: float) -> str:
    return f"{t:g}" if t < 1000 else f"{t:.0f}"


# -- the viewer -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ViewerData:
    """What the viewer shows: ``layout`` (fisheye, equirect or flat), the dome's tilt and aperture,
    the playback rate, and the frames (``frame``, ``src`` a data URL, ``right`` the right eye's)."""

    layout: str
    frames: tuple[dict, ...]
    tilt: float = 0.0
    aperture: float = 180.0
    fps: float = 12.0
    of: int = 0  # how many frames the job has finished (the viewer may show fewer)

    @property
    def stereo(self) -> bool:
        return any("right" in f for f in self.frames)

    def describe(self) -> str:
        what = {"fisheye": f"dome master, {self.aperture:g}° tilted {self.tilt:g}°", "equirect": "panorama",
                "flat": "flat frames"}[self.layout]
        shown = f"{len(self.frames)} of {self.of} frames" if self.of > len(self.frames) else f"{len(self.frames)} frames"
        return f"{what}{', stereo pairs' if self.stereo else ''}, {shown}"

    def to_json(self) -> dict:
        pitch = (90.0 - self.tilt) / 2 if self.layout == "fisheye" else 0.0
        return {"layout": self.layout, "tilt": self.tilt, "aperture": self.aperture, "fps": self.fps,
                "pitch": pitch, "frames": list(self.frames)}


def _viewer_asset(name: str) -> str:
    from .viewer import asset

    return asset(name)


def _pair(paths: list[str]) -> tuple[str, str] | None:
    """(left, right) when two paths differ only by an eye letter (L / R), else None."""
    if len(paths) != 2 or len(paths[0]) != len(paths[1]):
        return None
    diff = [i for i, (a, b) in enumerate(zip(*paths)) if a != b]
    if len(diff) != 1 or {paths[0][diff[0]], paths[1][diff[0]]} != {"L", "R"}:
        return None
    return tuple(sorted(paths, key=lambda p: p[diff[0]] != "L"))  # type: ignore[return-value]


def viewer_data(st: JobStatus, size: int = VIEWER_SIZE, count: int = VIEWER_FRAMES, fps: float = 12.0) -> ViewerData | None:
    """The viewer's frames (JPEG data URLs, cached beside the thumbnails) and layout; None without frames.

    The layout comes from the first frame's own metadata (the ``tgs:assembly``, ``tgs:tilt`` and
    ``tgs:aperture`` the assemble task writes; PNG keeps only the kind, then the tilt starts at 0 and
    the viewer's slider sets it).
    """
    per_frame: dict[int | None, list[str]] = {}
    for frame, rel in _final_outputs(st):
        per_frame.setdefault(frame, []).append(rel)
    items = [(f, rels) for f, rels in per_frame.items() if f is not None] or list(per_frame.items())
    if not items:
        return None
    if len(items) > count:
        step = (len(items) - 1) / max(1, count - 1)
        items = [items[round(k * step)] for k in range(count)]
    cache = os.path.join(state_dir(st.root, st.namespace), VIEWER_DIR)
    scratch = None if _writable(cache) else tempfile.TemporaryDirectory(prefix="farm-viewer-")
    try:
        if scratch is not None:
            cache = scratch.name
        frames, meta, used = [], None, set()
        for frame, rels in items:
            pair = _pair(rels)
            entry = {"frame": frame}
            try:
                if meta is None:
                    meta = read_image(output_path(st.root, pair[0] if pair else rels[0])).metadata
                entry["src"] = _jpeg(st.root, pair[0] if pair else rels[0], size, cache, used)
                if pair:
                    entry["right"] = _jpeg(st.root, pair[1], size, cache, used)
            except (ImageIOError, OSError, FarmError):
                continue  # the frame grid says why it does not show
            frames.append(entry)
        if scratch is None:
            _prune(cache, used, ".jpg")
    finally:
        if scratch is not None:
            scratch.cleanup()
    if not frames:
        return None
    meta = meta or {}
    kind = str(meta.get("tgs:assembly", ""))
    layout = kind if kind in ("fisheye", "equirect") else "flat"
    tilt = float(meta.get("tgs:tilt", 0.0)) if layout == "fisheye" else 0.0
    aperture = float(meta.get("tgs:aperture", 180.0)) if layout == "fisheye" else 180.0
    return ViewerData(layout, tuple(frames), tilt, aperture, fps, len(per_frame))


def _jpeg(root: str, rel: str, size: int, cache: str, used: set[str]) -> str:
    full = output_path(root, rel)
    stat = os.stat(full)
    key = f"{_THUMB_VERSION}\0viewer\0{rel}\0{stat.st_size}\0{stat.st_mtime_ns}\0{size}"
    path = os.path.join(cache, hashlib.sha256(key.encode()).hexdigest()[:24] + ".jpg")
    used.add(os.path.basename(path))
    if not os.path.exists(path):
        write_image(path, thumbnail(full, size), ("R", "G", "B"), {"Compression": "jpeg:85"}, bits=8)
    with open(path, "rb") as fh:
        return "data:image/jpeg;base64," + base64.b64encode(fh.read()).decode("ascii")


def viewer_html(view: ViewerData, width: int = 720, height: int = 450) -> str:
    """The viewer's block: its controls, its data (JSON) and its script, all inline."""
    import json

    extra = ""
    if view.layout == "fisheye":
        extra += (f'<label>dome tilt <input class="tilt" type="range" min="0" max="90" step="1" value="{view.tilt:g}">'
                  '</label><label>seat <input class="seat" type="range" min="0" max="0.8" step="0.05" value="0">'
                  '</label>')
    if view.layout != "flat":
        extra += '<label>fov <input class="fov" type="range" min="30" max="150" step="1" value="100"></label>'
    if view.stereo:
        extra += ('<select class="stereo" aria-label="stereo"><option value="anaglyph">anaglyph (red/cyan)</option>'
                  '<option value="side_by_side">side by side</option></select>')
    hint = {"fisheye": "drag to look around the dome from the audience seat (seat: radii behind the centre)",
            "equirect": "drag to look around", "flat": "the frames as rendered"}[view.layout]
    block = (_viewer_asset("viewer.html").replace("{layout}", view.layout).replace("{width}", str(width))
             .replace("{height}", str(height)).replace("{extra}", extra).replace("{hint}", html.escape(hint)))
    data = json.dumps(view.to_json(), separators=(",", ":")).replace("</", "<\\/")
    return (block + f'<script type="application/json" id="tgs-viewer-data">{data}</script>'
            + f"<script id=\"tgs-viewer-script\">{_viewer_asset('viewer.js')}</script>")


# -- picture checks ---------------------------------------------------------------------------------------
def _qc_section(st: JobStatus) -> str:
    """Each QC report's checks (the qc tasks' JSON) and each final frame's journaled statistics."""
    from .status import load_job

    try:
        loaded = load_job(st.root, st.namespace)
    except FarmError:
        return ""
    e = html.escape
    out = []
    for tid, info in sorted(loaded.state.tasks.items()):
        if not tid.startswith("qc."):
            continue
        meta = info.last_done.meta.get("qc", {}) if info.last_done is not None else {}
        rel = meta.get("report") or f"qc/{tid[3:]}.json"
        out.append(_qc_report_table(tid, st.root, rel, info.state))
    rows = []
    for tid, info in loaded.state.tasks.items():
        stats = info.last_done.meta.get("qc") if info.state == "done" and info.last_done is not None else None
        if not isinstance(stats, dict) or "mean_luminance" not in stats or tid.startswith("qc."):
            continue
        frame = _frame_of(tid)
        problems = stats.get("problems") or []
        cells = [_num(stats.get("mean_luminance")), _num(stats.get("min")), _num(stats.get("max")),
                 f'{stats.get("nan", 0)} / {stats.get("inf", 0)}', _pct(stats.get("black_share")),
                 _pct(stats.get("clipped_share"))]
        rows.append((frame, f'<tr><td>{e(tid)}</td>' + "".join(f"<td>{c}</td>" for c in cells)
                     + f'<td class="{"bad" if problems else "ok"}">{e("; ".join(problems)) or "ok"}</td></tr>'))
    if rows:
        rows.sort(key=lambda r: (r[0] is None, r[0] or 0))
        out.append('<details class="qc"><summary>frame statistics (journaled with each frame)</summary><table>'
                   "<tr><th>task</th><th>mean luminance</th><th>min</th><th>max</th><th>NaN / Inf</th>"
                   "<th>black</th><th>clipped</th><th>problems</th></tr>" + "".join(r for _, r in rows) + "</table></details>")
    return "".join(out)


def _frame_of(tid: str) -> int | None:
    parts = tid.split(".")
    return int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else None


def _qc_report_table(tid: str, root: str, rel: str, state: str) -> str:
    import json

    from .tasks.qc import failed_report_path

    e = html.escape
    if state != "done" and os.path.exists(output_path(root, failed_report_path(rel))):
        rel = failed_report_path(rel)  # the report of the run that failed, not an earlier good one
    try:
        with open(output_path(root, rel), encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError, FarmError):
        return f'<p class="qc">{e(tid)} ({e(state)}): <span class="muted">no report at {e(rel)}</span></p>'
    verdict = "passed" if data.get("passed") else "FAILED"
    parts = [f'<p class="qc"><b>{e(tid)}</b> ({e(state)}): <span class="{"ok" if data.get("passed") else "bad"}">'
             f"{verdict}</span> · {e(rel)}</p>"]
    for view, rep in (data.get("views") or {"main": data}).items():
        rows = []
        for c in rep.get("checks", []):
            flagged = ", ".join(f'{f["frame"]}' + (f' ({e(f["note"])})' if f.get("note") else "")
                                for f in c.get("flagged", [])[:20])
            status = "skipped: " + c["skipped"] if c.get("skipped") else ("ok" if c.get("passed") else "flagged " + flagged)
            rows.append(f'<tr><td>{e(c["name"])}</td><td>{_num(c.get("value"))}</td><td>{_num(c.get("threshold"))}</td>'
                        f'<td class="{"ok" if c.get("passed") else "bad"}">{e(status)}</td>'
                        f'<td class="muted">{e(c.get("about", ""))}</td></tr>')
        parts.append(f'<table class="qc"><tr><th>{e(view)}: check</th><th>value</th><th>threshold</th><th>result</th>'
                     f'<th>what the number is</th></tr>{"".join(rows)}</table>')
    return "".join(parts)


def _num(v) -> str:
    return "–" if v is None else f"{v:.4g}" if isinstance(v, float) else html.escape(str(v))


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.2f}%"
