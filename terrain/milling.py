"""CNC milling of a terrain model from a block: gouge-free raster toolpaths, G-code, a picture.

The model fills the stock's x/y footprint (keeping the terrain's aspect), its
lowest point ``base`` mm above the bottom of the stock, heights scaled like the
plan times ``exaggeration``. G-code is in millimetres with X0 Y0 at the
terrain's south-west corner and Z0 at the top of the stock (cutting is Z < 0).

Gouge-free compensation: the tool tip's height at each sample position p (a
square grid ``resolution`` mm apart) is the highest point the ball must clear
over its footprint, ``max_q S(q) + √(r² − |p − q|²) − r``, a grey dilation of
the surface by a sphere (:func:`tool_tip_surface`). Sampled like that, the
guarantee holds only at the samples, and between them a steep surface is
gouged (0.17 mm on sunset.ter at 0.25 mm). The planner therefore makes it hold
for the continuous (bilinear) terrain and for every point of every straight
move: it takes the exact maximum over each small cell (the terrain evaluated
on the union of its grid lines and the cell lines, bilinear on every piece), lets
the ball clear each cell at the cell's point nearest to p less a whole step
(so both ends of a move bound all of it), and rounds Z up. Terrain cells are
half a step wide. The price is extra material of about 1.5·resolution·slope on
steep ground; a finer ``resolution`` lowers it.

Two passes: roughing with a ball of ``rough_tool_radius`` in layers ``stepdown``
apart, leaving ``allowance`` mm, then finishing at ``stepover``. Both raster along
x in a zigzag and link lines along the edge at the gouge-free height; moves
between separate cuts rise to ``safe_height`` above the stock and rapid (G0).

Example
-------
>>> import numpy as np
>>> from terrain.heightfield import Heightfield
>>> hf = Heightfield(np.outer(np.hanning(33), np.hanning(33)) * 300, spacing=30.0)
>>> job = plan_milling(hf, MillSettings(stock=(60, 60, 30), tool_radius=2, resolution=0.5, stepover=1))
>>> job.gcode().splitlines()[0]
'(tgs-farm terrain milling job)'
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import ndimage

from .errors import TerrainParameterError
from .heightfield import Heightfield

__all__ = ["MillSettings", "MillPass", "MillJob", "plan_milling", "tool_tip_surface", "simulate_cut", "write_gcode", "render_toolpath"]


@dataclass(frozen=True)
class MillSettings:
    """What to mill and how (all lengths in millimetres, feeds in mm/min)."""

    stock: tuple[float, float, float] = field(default=(150.0, 150.0, 40.0), metadata={"doc": "Block size x, y, z in mm."})
    exaggeration: float = field(default=1.0, metadata={"doc": "Vertical exaggeration (1 = true scale)."})
    base: float = field(default=5.0, metadata={"doc": "Material left under the lowest terrain point, mm."})
    tool_radius: float = field(default=1.5, metadata={"doc": "Finishing ball-end cutter radius, mm."})
    rough_tool_radius: float | None = field(default=None, metadata={"doc": "Roughing ball-end radius, mm (default: 2 × tool_radius)."})
    stepover: float = field(default=0.5, metadata={"doc": "Distance between finishing raster lines, mm."})
    rough_stepover: float | None = field(default=None, metadata={"doc": "Distance between roughing lines, mm (default: the roughing radius)."})
    stepdown: float = field(default=3.0, metadata={"doc": "Depth of each roughing layer, mm."})
    allowance: float = field(default=0.5, metadata={"doc": "Material the roughing pass leaves above the surface, mm."})
    safe_height: float = field(default=5.0, metadata={"doc": "Height above the stock top for rapid moves, mm."})
    resolution: float = field(default=0.2, metadata={"doc": "Sampling step of the surface and the toolpath, mm (at most; fitted to the model width)."})
    feed: float = field(default=1200.0, metadata={"doc": "Cutting feed, mm/min."})
    plunge_feed: float = field(default=300.0, metadata={"doc": "Plunge feed, mm/min."})
    spindle: float = field(default=18000.0, metadata={"doc": "Spindle speed, rpm."})
    roughing: bool = field(default=True, metadata={"doc": "Run the roughing pass before finishing."})

    @property
    def rough_radius(self) -> float:
        return self.rough_tool_radius if self.rough_tool_radius is not None else 2.0 * self.tool_radius

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if len(self.stock) != 3 or not all(s > 0 for s in self.stock):
            out.append(("stock", f"expected three positive sizes in mm, got {self.stock}"))
        for name in ("exaggeration", "tool_radius", "stepover", "stepdown", "resolution", "feed", "plunge_feed"):
            if not getattr(self, name) > 0:
                out.append((name, f"must be positive, got {getattr(self, name)}"))
        for name in ("base", "allowance", "safe_height"):
            if not getattr(self, name) >= 0:
                out.append((name, f"must be ≥ 0, got {getattr(self, name)}"))
        if self.rough_tool_radius is not None and not self.rough_tool_radius > 0:
            out.append(("rough_tool_radius", f"must be positive, got {self.rough_tool_radius}"))
        if self.rough_stepover is not None and not self.rough_stepover > 0:
            out.append(("rough_stepover", f"must be positive, got {self.rough_stepover}"))
        if self.tool_radius > 0 and self.stepover > 2 * self.tool_radius:
            out.append(("stepover", f"{self.stepover} mm is wider than the cutter ({2 * self.tool_radius} mm)"))
        return out


@dataclass(frozen=True, eq=False)
class MillPass:
    """One tool's pass: continuous cuts (each an (N, 3) array of X, Y, Z in mm, G-code frame)."""

    name: str
    tool_radius: float
    cuts: tuple[np.ndarray, ...]


@dataclass(frozen=True, eq=False)
class MillJob:
    """A planned job: passes, the sampled surface it protects, and figures."""

    settings: MillSettings
    passes: tuple[MillPass, ...]
    surface: np.ndarray  # model surface in G-code Z (mm), [y, x] on the resolution grid
    resolution: float
    size: tuple[float, float, float]  # model x, y, relief (mm)
    scale: float  # mm of model per metre of terrain

    def stats(self) -> dict:
        s = self.settings
        feed_len = sum(float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))) for p in self.passes for c in p.cuts)
        ncuts = sum(len(p.cuts) for p in self.passes)
        rapid_len = 0.0
        pos = np.array([0.0, 0.0, s.safe_height])
        for p in self.passes:
            for c in p.cuts:
                rapid_len += (s.safe_height - pos[2]) + float(np.hypot(*(c[0, :2] - pos[:2])))
                pos = np.array([c[-1, 0], c[-1, 1], s.safe_height])
        minutes = feed_len / s.feed + ncuts * (s.safe_height + s.stock[2]) / s.plunge_feed + rapid_len / 5000.0
        return {
            "model_mm": tuple(round(v, 3) for v in self.size),
            "scale_mm_per_m": self.scale,
            "cuts": ncuts,
            "feed_length_mm": round(feed_len, 1),
            "deepest_z_mm": round(float(min(c[:, 2].min() for p in self.passes for c in p.cuts)), 3),
            "estimated_minutes": round(float(minutes), 1),
        }

    def gcode(self) -> str:
        return _gcode(self)


def _ball(radius: float, res: float, inflate: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Footprint and height offsets of a ball's underside, widened by ``inflate`` (a flat ring)."""
    reach = radius + inflate
    n = int(math.floor(reach / res + 1e-9))
    d = np.arange(-n, n + 1) * res
    dist = np.sqrt(d[None, :] ** 2 + d[:, None] ** 2)
    inside = dist <= reach + 1e-12
    flat = np.maximum(dist - inflate, 0.0)
    structure = np.where(inside, np.sqrt(np.maximum(radius * radius - flat * flat, 0.0)) - radius, 0.0)
    return inside, structure


def tool_tip_surface(surface: np.ndarray, radius: float, res: float, inflate: float = 0.0) -> np.ndarray:
    """Lowest gouge-free height of a ball-end tool's tip over each sample of ``surface``.

    ``max over q within r of surface(q) + √(r² − |p − q|²) − r`` on a grid ``res``
    apart (edges extended), i.e. a grey dilation by a sphere. ``inflate`` widens
    the sphere by a flat ring, so the result also holds for every tool position
    and surface point within ``inflate`` of the samples.

    Example
    -------
    >>> s = np.zeros((9, 9)); s[4, 4] = 1.0  # a 1 mm spike
    >>> t = tool_tip_surface(s, 2.0, 1.0)
    >>> float(t[4, 4]), round(float(t[4, 5]), 4)  # over it, and 1 mm aside: 1 + √3 − 2
    (1.0, 0.7321)
    """
    inside, structure = _ball(radius, res, inflate)
    return ndimage.grey_dilation(surface, footprint=inside, structure=structure, mode="nearest")


@numba.njit(cache=True, parallel=True)
def _dilate_cells(cell_max, structure, n, f, ny, nx):
    # tip at tool position (j, i) = q node (j·f, i·f): max over the terrain cells near it of (the
    # cell's maximum + the ball's offset at the cell's nearest point); cells beyond the edge repeat
    # the edge ones
    nyq, nxq = cell_max.shape
    out = np.empty((ny, nx))
    for j in numba.prange(ny):
        for i in range(nx):
            best = -np.inf
            for dj in range(-n - 1, n + 1):
                cj = min(max(j * f + dj, 0), nyq - 1)
                for di in range(-n - 1, n + 1):
                    st = structure[dj + n + 1, di + n + 1]
                    if st == -np.inf:
                        continue
                    ci = min(max(i * f + di, 0), nxq - 1)
                    v = cell_max[cj, ci] + st
                    if v > best:
                        best = v
            out[j, i] = best
    return out


def _safe_tip(cell_max: np.ndarray, radius: float, res: float, f: int, shape: tuple[int, int]) -> np.ndarray:
    """Tool-tip heights at the tool positions (every ``f``-th node of the finer terrain grid).

    ``cell_max`` is the surface's maximum over each terrain cell (``res / f`` wide). Every point c of
    a move from a tool position p to a neighbour is within ``res`` of p, so the ball, clearing each
    cell at the cell's point nearest to p less ``res``, clears it from c too: both ends of a move
    bound the whole move, and so does the straight line between them (+ 2 µm for the G-code's
    rounding of X and Y).
    """
    q = res / f
    n = int(math.floor((radius + res) / q)) + 1
    off = (np.arange(-n - 1, n + 1) + 0.5) * q  # cell centres relative to p
    gap = np.maximum(np.abs(off) - 0.5 * q, 0.0)
    dist = np.sqrt(gap[None, :] ** 2 + gap[:, None] ** 2)  # p to the nearest point of the cell
    d = np.maximum(dist - res - 0.002, 0.0)
    structure = np.where(dist - res - 0.002 <= radius, np.sqrt(np.maximum(radius * radius - d * d, 0.0)) - radius, -np.inf)
    return _dilate_cells(np.ascontiguousarray(cell_max), structure, n, f, shape[0], shape[1])


_REFINE = 2  # terrain cells per tool step: finer cells, tighter bound, 4× the work per step


def _cell_max_1d(u: np.ndarray, coords: np.ndarray, samples: np.ndarray, axis: int) -> np.ndarray:
    """Max of ``u`` (on ``coords``) over each closed interval between consecutive ``samples`` along ``axis``."""
    a = np.searchsorted(coords, samples - 1e-9)
    a = np.minimum(a, coords.size - 1)
    inner = np.maximum.reduceat(u, a[:-1], axis=axis) if a.size > 1 else u
    ends = np.take(u, a[1:], axis=axis)
    return np.maximum(inner, ends)


def _sample_surface(hf: Heightfield, s: MillSettings):
    """The model surface in G-code Z at the samples, and its exact maximum over each sample cell.

    The terrain is bilinear between its nodes. Evaluated on the union of the terrain's grid lines and
    the sample lines, it is bilinear on every small rectangle, so each sample cell's maximum is the
    maximum over the union points in it.
    """
    ny, nx = hf.shape
    width_m, depth_m = (nx - 1) * hf.spacing, (ny - 1) * hf.spacing
    sx, sy, sz = s.stock
    scale = min(sx / width_m, sy / depth_m)
    z = hf.heights.astype(np.float64)
    if hf.nodata is not None and hf.nodata.any():
        z = np.where(hf.nodata, np.min(z[~hf.nodata]), z)
    lo, hi = float(z.min()), float(z.max())
    relief = (hi - lo) * scale * s.exaggeration
    if s.base + relief > sz + 1e-9:
        most = (sz - s.base) / ((hi - lo) * scale) if hi > lo and sz > s.base else 0.0
        raise TerrainParameterError(
            "exaggeration", f"the model is {s.base + relief:.1f} mm tall (base {s.base:g} + relief {relief:.1f}) but the stock is {sz:g} mm; "
            f"use exaggeration ≤ {most:.3g} or a thicker stock"
        )
    cell = hf.spacing * scale  # mm between terrain nodes
    mx, my = width_m * scale, depth_m * scale
    res = mx / math.ceil(mx / s.resolution - 1e-9)  # tool positions on both x edges
    f = _REFINE
    nx_t = int(round(mx / res)) + 1
    ny_t = math.ceil(my / res - 1e-9) + 1  # the last row may overhang the model by < res
    xs = np.arange(nx_t) * res
    ys = np.arange(ny_t) * res
    xq = np.arange((nx_t - 1) * f + 1) * (res / f)
    yq = np.arange((ny_t - 1) * f + 1) * (res / f)
    to_z = lambda h: s.base + (h - lo) * scale * s.exaggeration - sz  # G-code Z (stock top = 0)

    def interp(yc: np.ndarray, xc: np.ndarray) -> np.ndarray:
        yy, xx = np.meshgrid(yc / cell, xc / cell, indexing="ij")
        return to_z(ndimage.map_coordinates(z, [yy, xx], order=1, mode="nearest"))

    ux = np.unique(np.concatenate([xq, np.arange(nx) * cell]))
    uy = np.unique(np.concatenate([yq, np.arange(ny) * cell]))
    ux, uy = ux[ux <= xq[-1] + 1e-9], uy[uy <= yq[-1] + 1e-9]
    cell_max = _cell_max_1d(_cell_max_1d(interp(uy, ux), ux, xq, 1), uy, yq, 0)
    return interp(ys, xs), cell_max, scale, res, f, (mx, my, relief)


def _raster(target: np.ndarray, res: float, step_rows: int, top: float | None = None) -> list[np.ndarray]:
    """Zigzag lines along x every ``step_rows`` rows, linked along the edges; returns cuts.

    ``top``: points at or above it cut nothing; lines entirely there are skipped,
    breaking the path into separate cuts.
    """
    ny, nx = target.shape
    rows = list(range(0, ny, step_rows))
    if rows[-1] != ny - 1:
        rows.append(ny - 1)
    xs = np.arange(nx) * res
    cuts: list[np.ndarray] = []
    current: list[np.ndarray] = []
    forward = True
    prev_row = None
    for r in rows:
        line_z = target[r]
        if top is not None and np.all(line_z >= top - 1e-9):
            if current:
                cuts.append(np.concatenate(current))
                current = []
            prev_row = None
            continue
        order = slice(None) if forward else slice(None, None, -1)
        line = np.column_stack([xs[order], np.full(nx, r * res), line_z[order]])
        if current and prev_row is not None:
            col = int(current[-1][-1, 0] / res + 0.5)  # the edge the last line ended at
            link_rows = np.arange(prev_row + 1, r)
            if link_rows.size:
                current.append(np.column_stack([np.full(link_rows.size, col * res), link_rows * res, target[link_rows, col]]))
        current.append(line)
        prev_row = r
        forward = not forward
    if current:
        cuts.append(np.concatenate(current))
    return [_simplify(c) for c in cuts]


def _simplify(path: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Drop points that lie on the straight line through their neighbours (same motion, fewer G-code lines)."""
    if len(path) < 3:
        return path
    a, b, c = path[:-2], path[1:-1], path[2:]
    ab, ac = b - a, c - a
    cross = np.cross(ab, ac)
    on_line = (np.linalg.norm(cross, axis=1) <= tol * np.maximum(np.linalg.norm(ac, axis=1), 1e-12)) & (np.einsum("ij,ij->i", ab, ac) > 0)
    keep = np.concatenate([[True], ~on_line, [True]])
    return path[keep]


def plan_milling(hf: Heightfield, settings: MillSettings | None = None) -> MillJob:
    """Plan roughing and finishing toolpaths that mill ``hf`` from a block.

    Example
    -------
    >>> from terrain.heightfield import Heightfield
    >>> hf = Heightfield(np.random.default_rng(0).uniform(0, 50, (20, 20)), spacing=10.0)
    >>> job = plan_milling(hf, MillSettings(stock=(40, 40, 20), tool_radius=1, resolution=0.5, stepover=1))
    >>> [p.name for p in job.passes]
    ['roughing', 'finishing']
    """
    s = settings or MillSettings()
    problems = s.validate()
    if problems:
        name, message = problems[0]
        raise TerrainParameterError(name, message + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    surface, cell_max, scale, res, f, size = _sample_surface(hf, s)
    passes = []
    if s.roughing:
        rr = s.rough_radius
        tip = _safe_tip(cell_max + s.allowance, rr, res, f, surface.shape)
        step_rows = max(1, int(round((s.rough_stepover or rr) / res)))
        cuts: list[np.ndarray] = []
        level, above = 0.0, 0.0
        floor = float(tip.min())
        while level > floor - 1e-9:
            level = max(level - s.stepdown, floor)
            layer = np.maximum(tip, level)
            cuts += _raster(layer, res, step_rows, top=above)
            above = level
            if level <= floor:
                break
        passes.append(MillPass("roughing", rr, tuple(cuts)))
    tip = _safe_tip(cell_max, s.tool_radius, res, f, surface.shape)
    step_rows = max(1, int(round(s.stepover / res)))
    passes.append(MillPass("finishing", s.tool_radius, tuple(_raster(tip, res, step_rows))))
    return MillJob(s, tuple(passes), surface, res, size, scale)


def _up(z: float) -> float:
    """Round Z up to the G-code's 0.001 mm, never down into the model."""
    return math.ceil(z * 1000.0 - 1e-6) / 1000.0


def _gcode(job: MillJob) -> str:
    s = job.settings
    safe = s.safe_height
    mx, my, relief = job.size
    out = [
        "(tgs-farm terrain milling job)",
        f"(stock {s.stock[0]:g} x {s.stock[1]:g} x {s.stock[2]:g} mm; model {mx:.2f} x {my:.2f} mm, relief {relief:.2f} mm, "
        f"exaggeration {s.exaggeration:g}, scale {job.scale:.6g} mm/m)",
        "(origin: X0 Y0 = south-west corner of the terrain, Z0 = top of the stock)",
        "G21 G90 G17 G94",
        f"G0 Z{safe:.3f}",
    ]
    tool_on = None
    for p in job.passes:
        if tool_on is not None and not math.isclose(tool_on, p.tool_radius):
            out += ["M5", f"G0 Z{safe:.3f}", f"M0 (change to a ball-end cutter of radius {p.tool_radius:g} mm, set Z0 on the stock top)"]
            tool_on = None
        out.append(f"({p.name}: ball-end radius {p.tool_radius:g} mm, {len(p.cuts)} cuts)")
        if tool_on is None:
            out.append(f"M3 S{s.spindle:.0f}")
            tool_on = p.tool_radius
        for cut in p.cuts:
            x0, y0, z0 = cut[0]
            out.append(f"G0 X{x0:.3f} Y{y0:.3f}")
            out.append(f"G1 Z{_up(z0):.3f} F{s.plunge_feed:.0f}")
            first = True
            for x, y, z in cut[1:]:
                out.append(f"G1 X{x:.3f} Y{y:.3f} Z{_up(z):.3f}" + (f" F{s.feed:.0f}" if first else ""))
                first = False
            out.append(f"G0 Z{safe:.3f}")
    out += ["M5", f"G0 Z{safe:.3f}", "G0 X0 Y0", "M30", ""]
    return "\n".join(out)


def write_gcode(path: str | os.PathLike, job: MillJob) -> None:
    """Write the job's G-code atomically."""
    from .formats._atomic import atomic_write_text

    atomic_write_text(path, job.gcode())


@numba.njit(cache=True)
def _stamp(cut, xs_n, ys_n, res, radius, out):
    # lower surface of the ball at every grid point it passes over
    r2 = radius * radius
    n = int(radius / res) + 1
    for k in range(cut.shape[0]):
        cx, cy, cz = cut[k, 0], cut[k, 1], cut[k, 2]
        i0 = int(round(cx / res))
        j0 = int(round(cy / res))
        for j in range(max(0, j0 - n), min(ys_n, j0 + n + 1)):
            dy = j * res - cy
            for i in range(max(0, i0 - n), min(xs_n, i0 + n + 1)):
                dx = i * res - cx
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    z = cz + radius - math.sqrt(r2 - d2)
                    if z < out[j, i]:
                        out[j, i] = z


def simulate_cut(moves: list[tuple[float, np.ndarray]], shape: tuple[int, int], res: float, top: float = 0.0, step: float | None = None) -> np.ndarray:
    """Material surface left by ball-end moves: ``moves`` = [(radius, (N, 3) polyline), ...].

    Each polyline is walked in steps of ``step`` (default res/2) and the ball's
    lower surface stamped on the grid; the result starts at the stock top ``top``.
    """
    out = np.full(shape, float(top))
    step = step or res / 2
    for radius, path in moves:
        path = np.asarray(path, np.float64)
        if len(path) > 1:
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            t = np.concatenate([[0.0], np.cumsum(seg)])
            fine = np.arange(0.0, t[-1] + step, step)
            fine = np.minimum(fine, t[-1])
            path = np.column_stack([np.interp(fine, t, path[:, k]) for k in range(3)])
        _stamp(path, shape[1], shape[0], res, float(radius), out)
    return out


def render_toolpath(job: MillJob, path: str | os.PathLike, *, dpi: int = 110) -> None:
    """A PNG of the job: plan view of both passes over the surface, and a section through the middle."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from projections.imageio import write_image

    s = job.settings
    res = job.resolution
    ny, nx = job.surface.shape
    mx, my = (nx - 1) * res, (ny - 1) * res
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1, 1.2]})
    ax.imshow(job.surface, origin="lower", extent=(0, mx, 0, my), cmap="terrain")
    colours = {"roughing": "tab:orange", "finishing": "black"}
    for p in job.passes:
        for k, cut in enumerate(p.cuts):
            ax.plot(cut[:, 0], cut[:, 1], lw=0.25 if p.name == "finishing" else 0.6, color=colours.get(p.name, "blue"),
                    label=f"{p.name} (r {p.tool_radius:g} mm)" if k == 0 else None)
    ax.set(title="toolpath, plan view (mm)", xlabel="X", ylabel="Y", xlim=(-2, mx + 2), ylim=(-2, my + 2))
    rapids = []
    for p in job.passes:
        for cut in p.cuts:
            rapids.append(cut[0, :2])
            rapids.append(cut[-1, :2])
    if len(rapids) > 2:
        r = np.array(rapids[1:-1]).reshape(-1, 2, 2)
        for seg in r:
            ax.plot(seg[:, 0], seg[:, 1], color="tab:red", lw=0.8, ls="--")
        ax.plot([], [], color="tab:red", lw=0.8, ls="--", label=f"rapids at Z {s.safe_height:g}")
    ax.legend(loc="upper right", fontsize=8)
    fin = job.passes[-1]
    lines_y = np.unique(np.concatenate([c[:, 1] for c in fin.cuts]))
    y_mid = float(lines_y[np.argmin(np.abs(lines_y - my / 2))])
    row = int(round(y_mid / res))
    xs = np.arange(nx) * res
    bx.fill_between(xs, -s.stock[2], job.surface[row], color="0.85", label="terrain (model)")
    bx.plot(xs, job.surface[row], color="k", lw=0.8)
    for p in job.passes:
        pts = np.concatenate(p.cuts)
        ys = np.unique(pts[:, 1])
        y_line = ys[np.argmin(np.abs(ys - y_mid))]
        sel = pts[pts[:, 1] == y_line]
        ux, inv = np.unique(sel[:, 0], return_inverse=True)
        deepest = np.full(ux.size, np.inf)
        np.minimum.at(deepest, inv, sel[:, 2])  # the lowest the tool got at each X over all layers
        bx.plot(ux, deepest, lw=0.7, color=colours.get(p.name, "blue"), label=f"{p.name} tool tip (Y {y_line:.1f})")
    bx.axhline(0, color="tab:brown", lw=0.8, label="stock top")
    bx.axhline(s.safe_height, color="tab:red", lw=0.8, ls="--", label="safe height (rapids)")
    bx.set(title=f"section at Y = {y_mid:.1f} mm", xlabel="X (mm)", ylabel="Z (mm)")
    bx.legend(loc="lower right", fontsize=8)
    st = job.stats()
    fig.suptitle(f"model {st['model_mm'][0]:.0f}×{st['model_mm'][1]:.0f} mm, relief {st['model_mm'][2]:.1f} mm, "
                 f"{st['cuts']} cuts, {st['feed_length_mm'] / 1000:.1f} m of feed, ≈{st['estimated_minutes']:.0f} min")
    fig.tight_layout()
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    write_image(os.fspath(path), rgba.astype(np.uint8), channels=("R", "G", "B"), bits=8)
