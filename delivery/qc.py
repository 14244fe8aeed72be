"""Picture checks (QC): each frame's statistics, its problems, and the checks over a whole sequence.

``frame_stats(pixels)`` is one pass over a linear float32 image (numba, by
rows in parallel): the mean and spread of its Rec.709 luminance
(0.2126 R + 0.7152 G + 0.0722 B, on linear light), the smallest and largest
channel value, how many pixels are NaN or infinite, and the share of black and
of clipped pixels. Render and assemble tasks return it in their metadata, so
the journal keeps it with each frame. ``frame_problems(stats, qc)`` says what
is wrong with one frame (black, blank, NaN/Inf, clipped) against the
thresholds of :class:`QcSettings` (the job's ``qc:`` section).

``sequence_checks(frame_paths, stats, qc, layout)`` runs the checks that need
the sequence or the pixels, before a deliverable is made; each gives one
number that the report shows, and the frames it flags:

- **black**, **blank**, **nonfinite**, **clipped**: the per-frame problems.
- **flicker**: each frame's mean luminance against the trend of its
  neighbours (a Theil–Sen line through up to ``flicker_window`` frames on each
  side, the frame itself left out, so one bad neighbour does not bend it); the
  number is the departure relative to the trend.
- **seams** (dome masters, panoramas: any projection of
  ``projections.PROJECTIONS``): where neighbouring pixels see different cube
  faces — located with the projection's own direction function and the face
  table of docs/conventions.md — the luminance change over three pixels across
  the boundary is compared with the change over the three pixels beside it on
  each side. A seamless image has a ratio near 1 (a smooth image changes
  evenly); an exposure step or a misaligned face makes it large.

Example
-------
>>> import numpy as np
>>> s = frame_stats(np.full((4, 4, 3), 0.5, np.float32))
>>> round(s["mean_luminance"], 6), s["nan"], s["black_share"]
(0.5, 0, 0.0)
>>> frame_problems(frame_stats(np.zeros((4, 4, 3), np.float32)), QcSettings())
['black: 100.0% of pixels at or below luminance 0.002 (a black frame has at least 98.0%)']
"""
from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

from .errors import DeliveryInputError, DeliverySpecError

__all__ = ["QcSettings", "frame_stats", "frame_problems", "sequence_checks", "QcReport", "Check", "Flag",
           "layout_assembly", "inside_mask", "read_linear", "seam_ratios", "flicker_departures",
           "write_qc_report", "REC709", "FACE_LETTERS"]

#: Rec.709 / sRGB luminance weights of linear R, G, B.
REC709 = (0.2126, 0.7152, 0.0722)
#: Cube faces in docs/conventions.md's order (as ``projections.rigs.FACES``).
FACE_LETTERS = ("f", "r", "b", "l", "t", "d")
#: A boundary between two faces needs this many pixel pairs before its ratio means anything.
MIN_SEAM_PAIRS = 8


@dataclass(frozen=True)
class QcSettings:
    """The ``qc:`` section: thresholds of the picture checks, and whether a failing frame is rendered again."""

    requeue: bool = field(default=False, metadata={"doc": "render a frame that fails its checks once more (on another "
                                                          "worker when there is one) before it counts as failed"})
    block: bool = field(default=True, metadata={"doc": "a failing sequence check fails the qc task, so the "
                                                       "deliverables that need its frames are not made"})
    black_level: float = field(default=0.002, metadata={"doc": "linear luminance at or below which a pixel is black"})
    black_share: float = field(default=0.98, metadata={"doc": "a frame with at least this share of black pixels is black"})
    blank_contrast: float = field(default=0.002, metadata={"doc": "a frame whose luminance standard deviation is below "
                                                                  "this fraction of its mean is blank (one flat colour)"})
    clip_level: float = field(default=1.0, metadata={"doc": "a pixel with a colour channel at or above this is clipped"})
    clipped_share: float = field(default=0.5, metadata={"doc": "the largest share of clipped pixels a frame may have"})
    nonfinite: int = field(default=0, metadata={"doc": "the most NaN or infinite pixels a frame may have"})
    flicker: float = field(default=0.05, metadata={"doc": "the largest departure of a frame's mean luminance from its "
                                                          "neighbours' trend, as a fraction of the trend"})
    flicker_window: int = field(default=3, metadata={"doc": "frames on each side the trend is fitted to (1 to 50)"})
    seams: bool = field(default=True, metadata={"doc": "check cube-face seams in dome masters and panoramas"})
    seam_ratio: float = field(default=3.0, metadata={"doc": "the largest ratio of the luminance gradient across a "
                                                            "cube-face boundary to the gradient beside it"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        for name in ("black_level", "clip_level", "flicker", "seam_ratio", "blank_contrast"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                out.append((name, f"expected a number >= 0, got {v!r}"))
        for name in ("black_share", "clipped_share"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                out.append((name, f"expected a share from 0 to 1, got {v!r}"))
        if not (isinstance(self.nonfinite, int) and self.nonfinite >= 0):
            out.append(("nonfinite", f"expected a pixel count >= 0, got {self.nonfinite!r}"))
        if not (isinstance(self.flicker_window, int) and 1 <= self.flicker_window <= 50):
            out.append(("flicker_window", f"expected 1 to 50 frames, got {self.flicker_window!r}"))
        if isinstance(self.seam_ratio, (int, float)) and self.seam_ratio <= 1:
            out.append(("seam_ratio", f"expected a ratio above 1 (a seamless image has about 1), got {self.seam_ratio!r}"))
        return out

    @classmethod
    def coerce(cls, value: Any) -> "QcSettings":
        """``value`` as settings: settings, None (the defaults) or a mapping of fields (a task's params)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            known = set(cls.__dataclass_fields__)
            unknown = sorted(set(value) - known)
            if unknown:
                raise DeliverySpecError(f"qc.{unknown[0]}", f"unknown QC setting (known: {', '.join(sorted(known))})")
            settings = cls(**value)
            problems = settings.validate()
            if problems:
                raise DeliverySpecError(f"qc.{problems[0][0]}", problems[0][1])
            return settings
        raise DeliverySpecError("qc", f"expected QC settings (a mapping), got {type(value).__name__}")


# -- one frame ----------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _kernels():
    """The numba kernels, compiled (and cached on disk) on first use: reading a spec imports no numba."""
    import numba

    wr, wg, wb = REC709

    @numba.njit(parallel=True, cache=True)
    def stats_rows(px, grey, mask, use_mask, black_level, clip_level, out):
        h, w = px.shape[0], px.shape[1]
        for i in numba.prange(h):
            s = 0.0
            ss = 0.0
            lo = math.inf
            hi = -math.inf
            nan = 0
            inf = 0
            black = 0
            clipped = 0
            n = 0
            for j in range(w):
                if use_mask and not mask[i, j]:
                    continue
                if grey:
                    r = px[i, j, 0]
                    g = r
                    b = r
                else:
                    r = px[i, j, 0]
                    g = px[i, j, 1]
                    b = px[i, j, 2]
                y = wr * r + wg * g + wb * b
                if y - y != 0.0:  # NaN or infinite somewhere (one test on the common path)
                    if r != r or g != g or b != b:
                        nan += 1
                    else:
                        inf += 1
                    continue
                s += y
                ss += y * y
                m = max(r, g, b)
                lo = min(lo, min(r, g, b))
                hi = max(hi, m)
                if y <= black_level:
                    black += 1
                if m >= clip_level:
                    clipped += 1
                n += 1
            out[i, 0] = s
            out[i, 1] = ss
            out[i, 2] = lo
            out[i, 3] = hi
            out[i, 4] = nan
            out[i, 5] = inf
            out[i, 6] = black
            out[i, 7] = clipped
            out[i, 8] = n

    return stats_rows


def frame_stats(pixels, qc: QcSettings | None = None, mask=None) -> dict:
    """Statistics of one linear image (H, W) or (H, W, C): the first three channels are R, G, B (one: grey).

    ``mask`` (H, W), when given, keeps only the pixels where it is non-zero (a
    dome's circle). Returns a small JSON-able dict: ``mean_luminance``,
    ``std_luminance`` (None when no pixel is finite), ``min``, ``max`` (of the
    finite channel values), ``nan``, ``inf`` (pixel counts), ``black_share``,
    ``clipped_share`` (of the finite pixels) and ``pixels`` (how many were counted).
    """
    import numpy as np

    qc = qc or QcSettings()
    px = np.asarray(pixels)
    if px.ndim == 2:
        px = px[..., None]
    if px.ndim != 3 or px.shape[2] < 1:
        raise DeliveryInputError("<pixels>", f"expected an image (H, W) or (H, W, C), got shape {px.shape}")
    grey = px.shape[2] < 3
    px = np.ascontiguousarray(px[..., :1] if grey else px[..., :3], dtype=np.float32)
    h, w = px.shape[:2]
    if mask is None:
        m, use = np.ones((1, 1), bool), False
    else:
        m = np.asarray(mask)
        m = np.ascontiguousarray(m if m.dtype == bool else m != 0)  # no copy of a bool mask
        if m.shape != (h, w):
            raise DeliveryInputError("<mask>", f"mask is {m.shape}, the image {(h, w)}")
        use = True
    rows = np.empty((h, 9), np.float64)
    _kernels()(px, grey, m, use, float(qc.black_level), float(qc.clip_level), rows)
    total = rows.sum(axis=0)
    n = int(total[8])
    mean = total[0] / n if n else None
    std = math.sqrt(max(0.0, total[1] / n - mean * mean)) if n else None
    return {
        "mean_luminance": float(mean) if n else None,
        "std_luminance": float(std) if n else None,
        "min": float(rows[:, 2].min()) if n else None,
        "max": float(rows[:, 3].max()) if n else None,
        "nan": int(total[4]),
        "inf": int(total[5]),
        "black_share": float(total[6] / n) if n else 0.0,
        "clipped_share": float(total[7] / n) if n else 0.0,
        "pixels": n,
    }


def frame_problems(stats: Mapping, qc: QcSettings | None = None) -> list[str]:
    """What is wrong with a frame of these ``frame_stats``: black, blank, NaN/Inf, clipped (empty: nothing)."""
    qc = qc or QcSettings()
    out = []
    nonfinite = int(stats.get("nan", 0)) + int(stats.get("inf", 0))
    if nonfinite > qc.nonfinite:
        out.append(f"nonfinite: {stats.get('nan', 0)} NaN and {stats.get('inf', 0)} infinite pixels "
                   f"(at most {qc.nonfinite})")
    mean, std = stats.get("mean_luminance"), stats.get("std_luminance")
    if mean is None or stats.get("pixels", 1) == 0:
        out.append("blank: no pixel has a finite value")
        return out
    if stats.get("black_share", 0.0) >= qc.black_share:
        out.append(f"black: {stats['black_share']:.1%} of pixels at or below luminance {qc.black_level:g} "
                   f"(a black frame has at least {qc.black_share:.1%})")
    elif std is not None and std < qc.blank_contrast * max(mean, qc.black_level):
        out.append(f"blank: one flat colour (luminance varies by {std / max(mean, 1e-30):.3%} of its mean; "
                   f"a picture varies by at least {qc.blank_contrast:.3%})")
    if stats.get("clipped_share", 0.0) > qc.clipped_share:
        out.append(f"clipped: {stats['clipped_share']:.1%} of pixels at or above {qc.clip_level:g} "
                   f"(at most {qc.clipped_share:.1%})")
    return out


# -- layouts and their cube faces ----------------------------------------------------------------------
def layout_assembly(layout: Any, shape: tuple[int, int] | None = None, metadata: Mapping | None = None):
    """The ``projections.Assembly`` a layout names, or None for a flat (perspective) image.

    ``layout`` is an Assembly, its ``to_dict()``, a mapping ``{"kind": "fisheye", "tilt": 60, …}``, a
    projection's name, or None/"flat". Parameters it lacks are read from the frame's ``metadata``
    (the ``tgs:`` attributes the assemble task writes into an EXR); its size comes from ``shape``
    (H, W). Raises ``DeliverySpecError`` for a kind no projection has.
    """
    from projections import PROJECTIONS, Assembly

    if layout is None or layout == "flat" or layout == "stereo":
        return None
    if isinstance(layout, Assembly):
        kind, params = layout.kind, dict(layout.params)
    elif isinstance(layout, str):
        kind, params = layout, {}
    elif isinstance(layout, Mapping):
        kind = layout.get("kind")
        params = dict(layout.get("params") or {k: v for k, v in layout.items() if k != "kind"})
    else:
        raise DeliverySpecError("layout", f"expected a projection name or an assembly, got {type(layout).__name__}")
    if kind in (None, "flat", "stereo", "stereo_crop"):
        return None
    if kind not in PROJECTIONS:
        raise DeliverySpecError("layout", f"unknown layout {kind!r} (known: flat, {', '.join(PROJECTIONS.names())})")
    for key, value in (metadata or {}).items():
        if key.startswith("tgs:") and key[4:] not in params and isinstance(value, (int, float)):
            params[key[4:]] = value
    if shape is not None:
        h, w = (int(v) for v in shape)
        params.update(size=h, width=w, height=h) if kind != "equirect" else params.update(width=w)
    params.pop("faces", None)
    return Assembly.make(kind, **params)


def _described(assembly) -> str:
    if assembly is None:
        return "flat"
    keys = ("aperture", "tilt") if assembly.kind == "fisheye" else ()
    extra = ", ".join(f"{k} {assembly.get(k):g}" for k in keys if assembly.get(k) is not None)
    return assembly.kind + (f" ({extra})" if extra else "")


@functools.lru_cache(maxsize=8)
def _face_map(kind: str, shape: tuple[int, int], params: tuple[float, ...]):
    """(H, W) int8: the cube face (index in FACE_LETTERS) each pixel centre sees, −1 outside the image."""
    import numpy as np

    from projections import PROJECTIONS

    proj = PROJECTIONS[kind]
    out = np.empty(shape, np.int8)
    _face_kernel()(_compiled_direction(proj.direction), shape[0], shape[1], np.asarray(params, np.float64), out)
    out.flags.writeable = False
    return out


def _compiled_direction(fn):
    from projections.remap import compile_direction

    return compile_direction(fn)


@functools.lru_cache(maxsize=None)
def _face_kernel():
    import numba
    from numba import types

    from projections.remap import DIRECTION, _to_face  # the inverse of docs/conventions.md's face table

    @numba.njit(types.void(DIRECTION, types.int64, types.int64, types.float64[::1], types.int8[:, ::1]),
                parallel=True, cache=True)
    def face_kernel(direction, h, w, params, out):
        for i in numba.prange(h):
            for j in range(w):
                inside, x, y, z = direction(i + 0.5, j + 0.5, params)
                if inside == 0.0:
                    out[i, j] = -1
                else:
                    f, _, _ = _to_face(x, y, z)
                    out[i, j] = f

    return face_kernel


def _geometry_params(assembly) -> tuple[tuple[int, int], tuple[float, ...]]:
    from projections import PROJECTIONS

    g = PROJECTIONS[assembly.kind].geometry(assembly)
    return tuple(g.shape), tuple(float(p) for p in g.params)


def inside_mask(assembly, shape: tuple[int, int]):
    """(H, W) bool: the pixels whose centre is inside the image (a dome's circle); None when all are."""
    if assembly is None:
        return None
    from projections import PROJECTIONS

    if not PROJECTIONS[assembly.kind].outside:
        return None
    gshape, params = _geometry_params(assembly)
    if gshape != tuple(shape):
        raise DeliveryInputError("<layout>", f"{_described(assembly)} is {gshape[1]}x{gshape[0]}, "
                                             f"the image {shape[1]}x{shape[0]}")
    return _face_map(assembly.kind, gshape, params) >= 0


@functools.lru_cache(maxsize=8)
def _seam_pairs(kind: str, shape: tuple[int, int], params: tuple[float, ...]):
    """Pixel runs across each face boundary: (flat indices (P, 4) of the segment ends, boundary id (P,)).

    A run is ten pixels along a row or a column, five on each side of the
    boundary, all inside the image and each half on one face: its segments
    are [0, 3] and [6, 9] beside the boundary and [3, 6] across it (indices
    into the run). The boundary id is ``6·a + b`` of the faces a < b.
    """
    import numpy as np

    faces = _face_map(kind, shape, params)
    h, w = shape
    idx, ids = [], []
    for axis in (1, 0):
        f = faces if axis == 1 else faces.T
        n = f.shape[1]
        if n < 10:
            continue
        # pixel k (the last one of side A) and k+1 (the first of side B) see different faces
        same = f[:, 1:] == f[:, :-1]
        good = (f >= 0)
        change = ~same & good[:, :-1] & good[:, 1:]
        rows, k = np.nonzero(change[:, 4:n - 5])
        k = k + 4
        ok = np.ones(len(k), bool)
        for d in range(1, 5):  # side A: k-4 .. k on one face; side B: k+1 .. k+5 on one face
            ok &= f[rows, k - d] == f[rows, k]
            ok &= f[rows, k + 1 + d] == f[rows, k + 1]
        rows, k = rows[ok], k[ok]
        a, b = f[rows, k].astype(np.int64), f[rows, k + 1].astype(np.int64)
        # the run is k-4 .. k+5; segment ends at k-4, k-1, k+2, k+5
        cols = np.stack([k - 4, k - 1, k + 2, k + 5], axis=1)
        flat = rows[:, None] * w + cols if axis == 1 else cols * w + rows[:, None]
        idx.append(flat)
        ids.append(np.minimum(a, b) * 6 + np.maximum(a, b))
    if not idx:
        return np.zeros((0, 4), np.int64), np.zeros(0, np.int64)
    flat, bid = np.concatenate(idx), np.concatenate(ids)
    flat.flags.writeable = False
    bid.flags.writeable = False
    return flat, bid


def seam_ratios(pixels, assembly) -> dict[str, float]:
    """Face boundary ("f|r") → mean |luminance change| across it over mean |change| beside it, for one frame.

    Boundaries with fewer than ``MIN_SEAM_PAIRS`` usable runs (NaN-free, in the image) are left out.
    The change beside a boundary is floored at 0.1% of the frame's mean luminance per pixel, so a flat
    area (a cloudless sky) does not make a tiny step look large.
    """
    import numpy as np

    if assembly is None:
        return {}
    px = np.asarray(pixels)
    shape = tuple(px.shape[:2])
    gshape, params = _geometry_params(assembly)
    if gshape != shape:
        raise DeliveryInputError("<layout>", f"{_described(assembly)} is {gshape[1]}x{gshape[0]}, "
                                             f"the image {shape[1]}x{shape[0]}")
    flat, bid = _seam_pairs(assembly.kind, gshape, params)
    if not len(bid):
        return {}
    colour = px.reshape(-1, px.shape[2] if px.ndim == 3 else 1)
    take = colour[flat.ravel()].astype(np.float64)
    lum = (take[:, :3] @ np.asarray(REC709)) if take.shape[1] >= 3 else take[:, 0]
    lum = lum.reshape(flat.shape)
    across = np.abs(lum[:, 2] - lum[:, 1])
    beside = 0.5 * (np.abs(lum[:, 1] - lum[:, 0]) + np.abs(lum[:, 3] - lum[:, 2]))
    good = np.isfinite(lum).all(axis=1)
    mean = float(np.mean(np.abs(lum[good]))) if good.any() else 0.0
    floor = 3 * 1e-3 * max(mean, 1e-12)  # a segment spans three pixels
    out = {}
    for b in np.unique(bid[good]):
        sel = good & (bid == b)
        if sel.sum() < MIN_SEAM_PAIRS:
            continue
        ratio = float(across[sel].mean() / max(float(beside[sel].mean()), floor))
        out[f"{FACE_LETTERS[b // 6]}|{FACE_LETTERS[b % 6]}"] = ratio
    return out


# -- the sequence -------------------------------------------------------------------------------------------
def flicker_departures(means: Sequence[float | None], window: int = 3) -> list[float | None]:
    """For each frame, |mean − trend| / trend, the trend a Theil–Sen line through its neighbours.

    Neighbours are the nearest frames with a mean (None: skipped), up to
    ``window`` on each side (more on one side at the ends of the sequence);
    a frame with fewer than three is given None.
    """
    import numpy as np

    pos = [i for i, m in enumerate(means) if m is not None and math.isfinite(m)]
    out: list[float | None] = [None] * len(means)
    for k, i in enumerate(pos):
        lo, hi = max(0, k - window), min(len(pos), k + window + 1)
        # at an end, take the missing neighbours from the other side
        if k - window < 0:
            hi = min(len(pos), hi + (window - k))
        if k + window + 1 > len(pos):
            lo = max(0, lo - (k + window + 1 - len(pos)))
        near = [pos[j] for j in range(lo, hi) if j != k]
        if len(near) < 3:
            continue
        x = np.asarray(near, np.float64)
        y = np.asarray([means[j] for j in near], np.float64)
        dx = x[:, None] - x[None, :]
        dy = y[:, None] - y[None, :]
        upper = np.triu(np.ones_like(dx, bool), 1)
        slope = float(np.median(dy[upper] / dx[upper]))
        intercept = float(np.median(y - slope * x))
        trend = slope * i + intercept
        out[i] = abs(means[i] - trend) / max(abs(trend), 1e-6)
    return out


@dataclass(frozen=True)
class Flag:
    """One frame a check flags: its number, the check's number for it, and a note (a face boundary)."""

    frame: int
    value: float | None
    note: str = ""


@dataclass(frozen=True)
class Check:
    """One sequence check: ``value`` is its number over the sequence (the worst frame), ``flagged`` the
    frames past ``threshold``; ``skipped`` says why it did not run (then it passes)."""

    name: str
    about: str
    value: float | None
    threshold: float | None
    flagged: tuple[Flag, ...] = ()
    skipped: str = ""

    @property
    def passed(self) -> bool:
        return not self.flagged


@dataclass(frozen=True)
class QcReport:
    """The checks of one sequence of frames, and each frame's statistics."""

    checks: tuple[Check, ...]
    frames: tuple[dict, ...]
    layout: str
    settings: QcSettings

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def check(self, name: str) -> Check:
        return next(c for c in self.checks if c.name == name)

    def failures(self) -> list[str]:
        """One line per flagged frame: "frame 12: seams 8.31 (f|r)"."""
        out = []
        for c in self.checks:
            for f in c.flagged:
                v = "" if f.value is None else f" {f.value:.4g}"
                out.append(f"frame {f.frame}: {c.name}{v}" + (f" ({f.note})" if f.note else ""))
        return out

    def summary(self) -> str:
        lines = [f"QC of {len(self.frames)} frames ({self.layout}): {'passed' if self.passed else 'FAILED'}"]
        for c in self.checks:
            if c.skipped:
                lines.append(f"  {c.name:<10} skipped: {c.skipped}")
                continue
            v = "-" if c.value is None else f"{c.value:.4g}"
            lines.append(f"  {c.name:<10} {v:>10}  (threshold {c.threshold:g})  "
                         + ("ok" if c.passed else f"{len(c.flagged)} frame(s): "
                            + ", ".join(str(f.frame) for f in c.flagged[:12])))
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {"passed": self.passed, "layout": self.layout, "settings": asdict(self.settings),
                "checks": [{"name": c.name, "about": c.about, "value": c.value, "threshold": c.threshold,
                            "passed": c.passed, "skipped": c.skipped or None,
                            "flagged": [asdict(f) for f in c.flagged]} for c in self.checks],
                "frames": list(self.frames)}


def read_linear(path: str, linear: bool | None = None):
    """(pixels (H, W, 3 or 1) float32 in linear light, metadata) of a frame file.

    Float formats (EXR, HDR) hold linear light; integer formats (PNG, TIFF) display (sRGB) colour,
    decoded here — unless ``linear`` says otherwise. A missing or undecodable file raises
    ``DeliveryInputError`` naming it.
    """
    import numpy as np

    from projections.errors import ProjectionError
    from projections.imageio import FLOAT_EXTENSIONS, read_image, srgb_to_linear

    try:
        image = read_image(path)
    except (ProjectionError, OSError) as exc:
        raise DeliveryInputError(path, getattr(exc, "message", None) or str(exc)) from None
    names = [c.upper() for c in image.channels]
    if all(c in names for c in "RGB"):
        px = image.pixels[..., [names.index(c) for c in "RGB"]]
    else:
        first = names.index("Y") if "Y" in names else 0
        px = image.pixels[..., first:first + 1]
    if linear is None:
        linear = os.path.splitext(path)[1].lower() in FLOAT_EXTENSIONS
    px = np.ascontiguousarray(px, np.float32)
    if not linear:
        px = srgb_to_linear(px).astype(np.float32)
    return px, dict(image.metadata)


def sequence_checks(frame_paths: Sequence[str], stats: Sequence[Mapping | None] | None = None,
                    qc: QcSettings | None = None, layout: Any = None, *, frames: Sequence[int] | None = None,
                    linear: bool | None = None) -> QcReport:
    """Check a sequence of frames (in order); see the module docstring.

    ``stats``: each frame's ``frame_stats`` when known (the journal's), else
    None (computed here from the file). ``layout``: see
    :func:`layout_assembly`; the seams are checked only in a projection whose
    parameters are known (given, or in the frames' metadata). ``frames``: the
    frame numbers (default 0, 1, …).
    """
    import numpy as np

    qc = qc or QcSettings()
    paths = [str(p) for p in frame_paths]
    numbers = list(frames) if frames is not None else list(range(len(paths)))
    if len(numbers) != len(paths):
        raise DeliverySpecError("frames", f"{len(numbers)} frame numbers for {len(paths)} frame files")
    known = list(stats) if stats is not None else [None] * len(paths)
    per_frame, seams = [], []
    assembly, seam_skip = None, ""
    for n, (path, number, st) in enumerate(zip(paths, numbers, known)):
        need_pixels = st is None or (qc.seams and layout is not None)
        px = meta = None
        if need_pixels:
            px, meta = read_linear(path, linear)
            if n == 0:
                try:
                    assembly = layout_assembly(layout, px.shape[:2], meta)
                except DeliveryInputError:
                    raise
                if assembly is not None:
                    seam_skip = _seam_skip(assembly, layout, meta)
        if st is None:
            st = frame_stats(px, qc, inside_mask(assembly, px.shape[:2]) if assembly is not None else None)
        entry = {"frame": number, "path": path, "stats": dict(st), "problems": frame_problems(st, qc)}
        if qc.seams and assembly is not None and not seam_skip and px is not None:
            ratios = seam_ratios(px, assembly)
            worst = max(ratios, key=ratios.get) if ratios else None
            entry["seams"] = {k: round(v, 4) for k, v in ratios.items()}
            seams.append((number, ratios[worst] if worst else None, worst or ""))
        per_frame.append(entry)
    checks = [_frame_check(per_frame, qc, name, about) for name, about in _FRAME_CHECKS]
    # flicker: on the frames that show a picture at all
    dark = {e["frame"] for e in per_frame if any(p.split(":")[0] in ("black", "blank") for p in e["problems"])}
    means = [None if e["frame"] in dark else e["stats"].get("mean_luminance") for e in per_frame]
    dep = flicker_departures(means, qc.flicker_window)
    for e, d in zip(per_frame, dep):
        e["flicker"] = None if d is None else round(d, 6)
    valid = [d for d in dep if d is not None]
    checks.append(Check("flicker", "departure of the mean luminance from the neighbours' trend (fraction)",
                        max(valid) if valid else None, qc.flicker,
                        tuple(Flag(e["frame"], d) for e, d in zip(per_frame, dep) if d is not None and d > qc.flicker),
                        "" if valid else "fewer than four frames with a picture"))
    about = "luminance gradient across a cube-face boundary over the gradient beside it (ratio)"
    if not qc.seams:
        checks.append(Check("seams", about, None, qc.seam_ratio, skipped="turned off (qc.seams: false)"))
    elif assembly is None:
        checks.append(Check("seams", about, None, qc.seam_ratio,
                            skipped="a flat image has no cube-face boundaries" if not seam_skip else seam_skip))
    elif seam_skip:
        checks.append(Check("seams", about, None, qc.seam_ratio, skipped=seam_skip))
    else:
        values = [v for _, v, _ in seams if v is not None]
        checks.append(Check("seams", about, max(values) if values else None, qc.seam_ratio,
                            tuple(Flag(f, v, b) for f, v, b in seams if v is not None and v > qc.seam_ratio)))
    return QcReport(tuple(checks), tuple(per_frame), _described(assembly), qc)


def _seam_skip(assembly, layout, meta: Mapping) -> str:
    """Why the seams cannot be located (empty: they can): a fisheye whose tilt or aperture nobody gave."""
    if assembly.kind != "fisheye":
        return ""
    if hasattr(layout, "params") and hasattr(layout, "kind"):  # an Assembly
        given = dict(layout.params)
    elif isinstance(layout, Mapping):
        given = dict(layout.get("params") or layout)
    else:
        given = {}
    lacking = [k for k in ("tilt", "aperture") if k not in given and f"tgs:{k}" not in meta]
    if lacking:
        return (f"the frames do not record the dome's {' and '.join(lacking)} (PNG and TIFF keep no numbers): "
                "give them in the layout")
    return ""


_FRAME_CHECKS = (
    ("black", "share of black pixels in the blackest frame"),
    ("blank", "luminance standard deviation over mean in the flattest frame"),
    ("nonfinite", "NaN and infinite pixels in the worst frame"),
    ("clipped", "share of clipped pixels in the worst frame"),
)


def _frame_check(per_frame: list[dict], qc: QcSettings, name: str, about: str) -> Check:
    def value(st: Mapping) -> float | None:
        if name == "black":
            return st.get("black_share")
        if name == "blank":
            mean, std = st.get("mean_luminance"), st.get("std_luminance")
            return None if mean is None or std is None or mean <= 0 else std / mean
        if name == "nonfinite":
            return float(st.get("nan", 0) + st.get("inf", 0))
        return st.get("clipped_share")

    threshold = {"black": qc.black_share, "blank": qc.blank_contrast, "nonfinite": float(qc.nonfinite),
                 "clipped": qc.clipped_share}[name]
    values = [value(e["stats"]) for e in per_frame]
    present = [v for v in values if v is not None]
    worst = (min(present) if name == "blank" else max(present)) if present else None
    flagged = tuple(Flag(e["frame"], v) for e, v in zip(per_frame, values)
                    if any(p.startswith(name + ":") for p in e["problems"]))
    return Check(name, about, worst, threshold, flagged)


def write_qc_report(report: QcReport | Mapping, path: str) -> None:
    """Write a QC report (or a mapping of them, e.g. one per view) as JSON, atomically."""
    from projections.files import atomic_write_text

    data = report.to_json() if isinstance(report, QcReport) else report
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, (set, tuple)):
        return list(value)
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")
