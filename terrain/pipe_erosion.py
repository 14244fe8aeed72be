"""Virtual-pipe (shallow-water) hydraulic erosion: Mei, Decaudin & Hu 2007; Šťava et al. 2008.

Every cell holds terrain ``b``, water depth ``d`` and suspended sediment ``s``
(all metres) and four outflow fluxes (m³/s) through virtual pipes to its four
neighbours. One step of ``dt`` seconds:

1. rain: ``d += rain·dt``, each cell times ``1 + rain_variation·(2u − 1)`` with
   ``u`` a counter-based hash of (seed, step, cell), so rain is seeded and the
   same on any number of threads;
2. fluxes: ``f += dt·A·g·Δh / l`` (``Δh`` the drop of the water surface to the
   neighbour, ``A`` the pipe cross-section, ``l`` the grid spacing), divided by
   ``1 + dt·c_f·|v| / d`` (Chézy bed friction), clipped at 0, then scaled by
   ``K = min(1, d·l² / (Σf·dt))`` so no cell gives more water than it holds;
3. water: ``d += dt·(Σ inflow − Σ outflow) / l²``;
4. velocity from the mean flux through the cell over the mean depth;
5. capacity ``C = Kc·max(sin(tilt), sin(min_tilt))·|v|``; where ``C > s`` the
   terrain gives ``Ks·dt·(C − s)``, else takes ``Kd·dt·(s − C)``;
6. sediment moves with the water (flux form, the default) or semi-Lagrangian
   (backtraced, bilinear: Mei et al.);
7. evaporation: ``d *= 1 − Ke·dt``.

Mei et al. use a constant ``A`` and no friction: on a slope the sheet of rain
then accelerates until every cell drains completely each step, so every speed
is ``l / dt`` whatever the depth. Here ``A`` defaults to the wetted section
``l·d`` (mean depth of the two cells) and ``friction`` to a Chézy ``c_f`` of
0.01, which gives the shallow-water speed ``sqrt(g·d·S / c_f)``: deeper water
runs faster. ``pipe_area=l**2, friction=0`` is the paper's model.

Boundaries are ``closed`` (no pipe leaves the grid) or ``open`` (each edge cell
drains into an outside cell of its own terrain height with no water); water
leaving an open edge takes its share of the cell's sediment, counted as
outflow.

Sediment transport. ``advection="flux"`` (the default) moves the load with the
pipes' water: each pipe takes the share of a cell's load that it takes of its
water (first-order upwind on the pipe fluxes; ``K`` keeps the shares ≤ 1), so
it conserves mass by construction and sediment carried into a basin settles
there. ``advection="semi-lagrangian"`` is Mei et al.'s scheme: backtraced and
sampled bilinearly, which does not conserve mass where the flow converges or
diverges; with ``conserve`` (default) a global mass fixer rescales the
suspended sediment after each advection to what it was before (Priestley
1993), and the correction it applied is reported. That correction is not
small: on the 1024² fBm terrain of ``benchmarks/bench_morph_erosion.py --pipe``,
200 steps, it moves 0.78 times the volume the erosion displaces, so a large
part of the semi-Lagrangian result is the fixer's global rescaling rather than
transport (on a uniform slope it even lays sediment on the upper slope, where
none comes from above; a test shows it). The flux form costs the same (14.9 s
of CPU against 15.4 s there) and displaces about 1.8 times the volume, since
the sediment that reaches a pit settles in it. Its weakness: on a uniform
slope, first-order upwind transport lets deposition bands a few cells apart
form in the deeper water downhill. Suspended sediment left at the end is
deposited where it is.

Every pass reads one buffer and writes another and sums go row by row in a
fixed order, so a run is the same bit for bit on any number of numba threads.

Example
-------
>>> y, x = np.mgrid[0:32, 0:32]
>>> out, rep = pipe_erosion(y * 2.0, steps=50, spacing=10.0, boundary="closed")
>>> rep.outflow == 0.0 and abs(rep.relative_drift) < 1e-9
True
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numba
import numpy as np

from .erosion import ErosionError, ErosionReport, _check, _problems, _unwrap, _volumes
from .heightfield import Heightfield

__all__ = ["PipeErosion", "PipeErosionState", "pipe_erosion", "pipe_erosion_state"]

BOUNDARIES = ("closed", "open")
ADVECTIONS = ("flux", "semi-lagrangian")
_PARALLEL_CELLS = 1 << 18  # from 512² up threads pay for themselves (as in terrain.erosion)
_TINY = 1e-200  # metres or m³/s: flushed to zero so dry cells never compute with subnormal numbers
_DRY = 1e-6  # metres: below this mean depth a cell has no velocity (a thin film's v = q / d is meaningless)


@numba.njit(cache=True, inline="always")
def _uniform(seed, step, cell):
    """splitmix64 of (seed, step, cell) → [0, 1): seeded rain that does not depend on the visiting order."""
    z = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(step) * np.uint64(0xBF58476D1CE4E5B9) \
        + np.uint64(cell) * np.uint64(0x94D049BB133111EB) + np.uint64(0x2545F4914F6CDD1D)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, inline="always")
def _rain_row(d, rows, j, step, rains, dt, rain, variation, seed):
    """Pass 1, one row: rain, seeded per cell and step."""
    ny, nx = d.shape
    acc = 0.0
    if rains:
        for i in range(nx):
            r = rain * dt
            if variation > 0.0:
                r *= 1.0 + variation * (2.0 * _uniform(seed, step, j * nx + i) - 1.0)
            d[j, i] += r
            acc += r
    rows[0, j] = acc


@numba.njit(cache=True, inline="always")
def _flux_row(b, d, f, u, v, rows, j, dt, area, gravity, friction, open_edges, l):
    """Pass 2, one row: each cell updates only its own four pipes, then K so nothing drains below zero."""
    ny, nx = d.shape
    cell_area = l * l
    push = dt * gravity / l  # flux gained per m² of pipe per metre of drop
    bout = 0.0
    for i in range(nx):
        hc = b[j, i] + d[j, i]
        total = 0.0
        damp = 1.0  # Chézy bed friction c_f·|v|·v / d, implicit so it only ever slows the flow
        if friction > 0.0:
            speed = math.sqrt(u[j, i] ** 2 + v[j, i] ** 2)
            damp = 1.0 / (1.0 + dt * friction * speed / max(d[j, i], _DRY))
        for k in range(4):
            jj = j + (k == 3) - (k == 2)
            ii = i + (k == 1) - (k == 0)
            if 0 <= jj < ny and 0 <= ii < nx:
                dh = hc - b[jj, ii] - d[jj, ii]
            elif open_edges:
                dh = d[j, i]  # an outside cell at the edge's terrain height, dry
            else:
                f[k, j, i] = 0.0
                continue
            inside = 0 <= jj < ny and 0 <= ii < nx
            a = area if area > 0.0 else l * 0.5 * (d[j, i] + (d[jj, ii] if inside else 0.0))
            q = (f[k, j, i] + push * a * dh) * damp
            q = q if q > _TINY else 0.0
            f[k, j, i] = q
            total += q
        if total > 0.0:
            scale = d[j, i] * cell_area / (total * dt)
            if scale < 1.0:
                for k in range(4):
                    f[k, j, i] *= scale
        if open_edges:
            bout += (f[0, j, i] if i == 0 else 0.0) + (f[1, j, i] if i == nx - 1 else 0.0) \
                + (f[2, j, i] if j == 0 else 0.0) + (f[3, j, i] if j == ny - 1 else 0.0)
    rows[1, j] = bout * dt / cell_area


@numba.njit(cache=True, inline="always")
def _erode_row(b, d, s, f, u, v, b2, d2, rows, j, fix, dt, capacity, ks, kd, min_sin, open_edges, flux_form, l):
    """Passes 3-5, one row: water, velocity, erosion or deposition, sediment leaving open edges."""
    ny, nx = d.shape
    cell_area = l * l
    per_area = dt / cell_area
    inv_l = 1.0 / l
    low = np.inf
    sed_out = 0.0
    mass = 0.0
    for i in range(nx):
        fin_w = f[1, j, i - 1] if i > 0 else 0.0
        fin_e = f[0, j, i + 1] if i < nx - 1 else 0.0
        fin_s = f[3, j - 1, i] if j > 0 else 0.0
        fin_n = f[2, j + 1, i] if j < ny - 1 else 0.0
        fout = f[0, j, i] + f[1, j, i] + f[2, j, i] + f[3, j, i]
        dn = d[j, i] + (fin_w + fin_e + fin_s + fin_n - fout) * per_area
        low = min(low, dn)
        dn = max(dn, 0.0)
        d2[j, i] = dn
        mean = 0.5 * (d[j, i] + dn)
        if mean > _DRY:
            across = 0.5 / (l * mean)  # mean flux through the cell over its section
            u[j, i] = (fin_w - f[0, j, i] + f[1, j, i] - fin_e) * across
            v[j, i] = (fin_s - f[2, j, i] + f[3, j, i] - fin_n) * across
        else:
            u[j, i] = 0.0
            v[j, i] = 0.0
        # central differences, one-sided on the edges
        gx = (b[j, min(i + 1, nx - 1)] - b[j, max(i - 1, 0)]) * (0.5 * inv_l if 0 < i < nx - 1 else inv_l)
        gy = (b[min(j + 1, ny - 1), i] - b[max(j - 1, 0), i]) * (0.5 * inv_l if 0 < j < ny - 1 else inv_l)
        g2 = gx * gx + gy * gy
        tilt = max(math.sqrt(g2 / (1.0 + g2)), min_sin)
        cap = capacity * tilt * math.sqrt(u[j, i] * u[j, i] + v[j, i] * v[j, i])
        sc = s[j, i] * fix
        if cap > sc:
            amount = ks * dt * (cap - sc)
            b2[j, i] = b[j, i] - amount
            sc += amount
        else:
            amount = kd * dt * (sc - cap)
            b2[j, i] = b[j, i] + amount
            sc -= amount
        if sc < _TINY:  # settles rather than decaying into subnormal numbers (very slow arithmetic)
            b2[j, i] += sc
            sc = 0.0
        if open_edges and not flux_form and d[j, i] > 0.0:
            edge = (f[0, j, i] if i == 0 else 0.0) + (f[1, j, i] if i == nx - 1 else 0.0) \
                + (f[2, j, i] if j == 0 else 0.0) + (f[3, j, i] if j == ny - 1 else 0.0)
            gone = sc * min(1.0, edge * dt / (d[j, i] * cell_area))  # the share of the water that left
            sc -= gone
            sed_out += gone
        s[j, i] = sc
        mass += sc
    rows[2, j] = low
    rows[3, j] = sed_out
    rows[4, j] = mass


@numba.njit(cache=True, inline="always")
def _advect_row(d, d2, s, s2, f, u, v, rows, j, dt, ke, flux_form, l):
    """Passes 6-7, one row: sediment advection (semi-Lagrangian: backtraced, bilinear; or with the pipes'
    water, each cell giving each pipe the share of its load that the pipe takes of its water), evaporation."""
    ny, nx = d.shape
    acc = 0.0
    evap = 0.0
    cells = dt / l  # m/s to cells per step
    per_area = dt / (l * l)
    edge_out = 0.0
    for i in range(nx):
        if flux_form:
            val = 0.0
            if d[j, i] > 0.0:
                fout = f[0, j, i] + f[1, j, i] + f[2, j, i] + f[3, j, i]
                share = s[j, i] * per_area / d[j, i]  # load per m³ of water leaving
                val = s[j, i] - share * fout
                edge_out += share * ((f[0, j, i] if i == 0 else 0.0) + (f[1, j, i] if i == nx - 1 else 0.0)
                                     + (f[2, j, i] if j == 0 else 0.0) + (f[3, j, i] if j == ny - 1 else 0.0))
            if i > 0 and d[j, i - 1] > 0.0:
                val += s[j, i - 1] * per_area / d[j, i - 1] * f[1, j, i - 1]
            if i < nx - 1 and d[j, i + 1] > 0.0:
                val += s[j, i + 1] * per_area / d[j, i + 1] * f[0, j, i + 1]
            if j > 0 and d[j - 1, i] > 0.0:
                val += s[j - 1, i] * per_area / d[j - 1, i] * f[3, j - 1, i]
            if j < ny - 1 and d[j + 1, i] > 0.0:
                val += s[j + 1, i] * per_area / d[j + 1, i] * f[2, j + 1, i]
            val = max(val, 0.0)  # K keeps the shares ≤ 1: this only clips rounding
            s2[j, i] = val
            acc += val
            gone = d2[j, i] * ke * dt
            if d2[j, i] - gone < _TINY:
                gone = d2[j, i]
            d2[j, i] -= gone
            evap += gone
            continue
        x = min(max(i - u[j, i] * cells, 0.0), nx - 1.0)
        y = min(max(j - v[j, i] * cells, 0.0), ny - 1.0)
        i0 = min(int(x), nx - 2)
        j0 = min(int(y), ny - 2)
        fx = x - i0
        fy = y - j0
        val = (s[j0, i0] * (1 - fx) * (1 - fy) + s[j0, i0 + 1] * fx * (1 - fy)
               + s[j0 + 1, i0] * (1 - fx) * fy + s[j0 + 1, i0 + 1] * fx * fy)
        s2[j, i] = val
        acc += val
        gone = d2[j, i] * ke * dt
        if d2[j, i] - gone < _TINY:  # the last film evaporates (no subnormal depths)
            gone = d2[j, i]
        d2[j, i] -= gone  # d (before this step's flow) is still read by the flux-form neighbours
        evap += gone
    rows[3, j] += edge_out
    rows[4, j] -= edge_out
    rows[5, j] = acc
    rows[6, j] = evap


@numba.njit(cache=True, parallel=True)
def _run_parallel(b, d, s, f, u, v, steps, rain_steps, dt, rain, variation, seed, area, gravity, capacity, ks, kd,
                  ke, min_sin, friction, open_edges, flux_form, conserve, l, budget):
    """All steps on numba threads; returns the final terrain, sediment and water (``b``, ``s``, ``d`` serve
    as buffers); ``f`` (4, ny, nx) and ``u``, ``v`` hold the last step's fluxes and velocity.

    Every pass reads what the previous one wrote and writes other arrays (or only its own cell), so the
    threads never race; ``budget`` gets [rain in, water out, evaporated, sediment out, |fixer
    correction|, fixer correction, lowest water depth seen] (volumes in metres × cells), summed row by
    row in a fixed order.
    """
    ny, nx = b.shape
    b2 = np.empty_like(b)
    d2 = np.empty_like(d)
    s2 = np.empty_like(s)
    rows = np.zeros((7, ny))
    lowest = np.inf
    fix = 1.0  # the mass fixer's factor, applied when the sediment is next read
    for step in range(steps):
        rains = step < rain_steps
        for j in numba.prange(ny):
            _rain_row(d, rows, j, step, rains, dt, rain, variation, seed)
        for j in numba.prange(ny):
            _flux_row(b, d, f, u, v, rows, j, dt, area, gravity, friction, open_edges, l)
        for j in numba.prange(ny):
            _erode_row(b, d, s, f, u, v, b2, d2, rows, j, fix, dt, capacity, ks, kd, min_sin, open_edges,
                       flux_form, l)
        for j in numba.prange(ny):
            _advect_row(d, d2, s, s2, f, u, v, rows, j, dt, ke, flux_form, l)
        before = 0.0
        after = 0.0
        for j in range(ny):  # fixed order: the same sums on any thread count
            before += rows[4, j]
            after += rows[5, j]
            budget[0] += rows[0, j]
            budget[1] += rows[1, j]
            budget[2] += rows[6, j]
            budget[3] += rows[3, j]
            lowest = min(lowest, rows[2, j])
        fix = before / after if conserve and after > 0.0 else 1.0
        budget[4] += abs(after - before) if conserve and after > 0.0 else 0.0
        budget[5] += (after - before) if conserve and after > 0.0 else 0.0
        b, b2 = b2, b
        s, s2 = s2, s
        d, d2 = d2, d
    budget[6] = lowest
    if fix != 1.0:
        for j in numba.prange(ny):
            for i in range(nx):
                s[j, i] *= fix
    return b, s, d


@contextlib.contextmanager
def _threads(n: int | None):
    """Run numba's parallel loops on ``n`` threads (None: as configured) — small grids go faster on one,
    where waking threads four times a step costs more than it saves; the results are the same bit for bit."""
    if n is None:
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(min(n, previous))
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# ---------------------------------------------------------------- the public function

@dataclass(frozen=True, eq=False)
class PipeErosionState:
    """What a virtual-pipe run leaves: terrain, water, sediment, velocity, and the water and sediment budget.

    ``heights`` already holds the suspended sediment deposited (so ``report`` compares like with like);
    ``sediment`` is what was suspended at the end, before that. Volumes in m³, depths in m, velocity in m/s
    (``velocity[0]`` along x / columns, ``velocity[1]`` along y / rows).
    """

    heights: np.ndarray
    water: np.ndarray
    sediment: np.ndarray
    velocity: np.ndarray
    report: ErosionReport
    dt: float
    rain: float
    water_outflow: float
    evaporated: float
    water_left: float
    mass_correction: float
    mass_correction_net: float
    min_water: float

    @property
    def water_drift(self) -> float:
        """rain − evaporated − outflow − water left: float rounding only (m³)."""
        return self.rain - self.evaporated - self.water_outflow - self.water_left

    def as_dict(self) -> dict:
        """The scalar figures (water budget, the mass fixer's correction), for metadata."""
        return {"dt": self.dt, "rain": self.rain, "water_outflow": self.water_outflow,
                "evaporated": self.evaporated, "water_left": self.water_left,
                "mass_correction": self.mass_correction, "mass_correction_net": self.mass_correction_net,
                "min_water": self.min_water}


def auto_dt(spacing: float, pipe_area: float | None = None, gravity: float = 9.81) -> float:
    """Half the explicit pipe model's stability bound, ``0.5·sqrt(l³ / (4·A·g))`` seconds.

    With the wetted section (``pipe_area`` None) ``A`` is taken as ``l²``: safe for water shallower than
    the grid spacing.

    Example
    -------
    >>> round(auto_dt(30.0), 3)
    0.437
    """
    area = spacing * spacing if pipe_area is None else pipe_area
    return 0.5 * math.sqrt(spacing ** 3 / (4.0 * area * gravity))


def _pipe_checks(steps, dt, rain, rain_variation, rain_steps, seed, capacity, erode, deposit, evaporate,
                 min_tilt, friction, pipe_area, gravity, boundary, spacing, check_rates: bool = True,
                 advection: str = "flux") -> None:
    for name, val in (("steps", steps), ("rain_steps", rain_steps), ("seed", seed)):
        if val is None and name == "rain_steps":
            continue
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)):
            raise ErosionError(name, f"expected an integer, got {val!r}")
    _check("steps", steps, 0, 10_000_000)
    if rain_steps is not None:
        _check("rain_steps", rain_steps, 0, math.inf)
    _check("seed", seed, 0, 2.0 ** 63, hi_open=True)
    _check("spacing", spacing, 0.0, math.inf, lo_open=True, hi_open=True)
    if dt is not None:
        _check("dt", dt, 0.0, math.inf, lo_open=True, hi_open=True)
    if pipe_area is not None:
        _check("pipe_area", pipe_area, 0.0, math.inf, lo_open=True, hi_open=True)
    _check("gravity", gravity, 0.0, math.inf, lo_open=True, hi_open=True)
    for name, val in (("rain", rain), ("friction", friction), ("capacity", capacity), ("erode", erode),
                      ("deposit", deposit), ("evaporate", evaporate)):
        _check(name, val, 0.0, math.inf, hi_open=True)
    _check("rain_variation", rain_variation, 0.0, 1.0)
    _check("min_tilt", min_tilt, 0.0, 90.0, hi_open=True)
    if boundary not in BOUNDARIES:
        raise ErosionError("boundary", f"expected one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    if advection not in ADVECTIONS:
        raise ErosionError("advection", f"expected one of {', '.join(ADVECTIONS)}, got {advection!r}")
    if not check_rates:
        return
    step = auto_dt(float(spacing), pipe_area, float(gravity)) if dt is None else float(dt)
    for name, rate in (("erode", erode), ("deposit", deposit), ("evaporate", evaporate)):
        if float(rate) * step > 1.0:
            raise ErosionError(name, f"{name} × dt must be ≤ 1 (a rate per second over a step of {step:g} s), "
                                     f"got {float(rate) * step:g}")


def pipe_erosion_state(surface, steps: int = 400, dt: float | None = None, rain: float = 0.002,
                       rain_variation: float = 0.0, rain_steps: int | None = None, seed: int = 0,
                       capacity: float = 0.01, erode: float = 0.5, deposit: float = 0.5, evaporate: float = 0.01,
                       min_tilt: float = 2.0, friction: float = 0.01, pipe_area: float | None = None,
                       gravity: float = 9.81,
                       boundary: str = "open", conserve: bool = True, spacing: float = 30.0,
                       water: np.ndarray | None = None, advection: str = "flux") -> PipeErosionState:
    """Run the virtual-pipe model and return everything it ends with (see :func:`pipe_erosion`).

    ``water`` is an optional starting water depth in metres (default dry).

    Example
    -------
    >>> st = pipe_erosion_state(np.zeros((8, 8)), steps=10, spacing=1.0, boundary="closed")
    >>> st.min_water >= 0.0 and abs(st.water_drift) < 1e-12
    True
    """
    h, spacing, _ = _unwrap(surface, spacing)
    _pipe_checks(steps, dt, rain, rain_variation, rain_steps, seed, capacity, erode, deposit, evaporate,
                 min_tilt, friction, pipe_area, gravity, boundary, spacing, advection=advection)
    h0 = np.ascontiguousarray(h, dtype=np.float64)
    if not np.isfinite(h0).all():
        raise ErosionError("heights", "contains NaN or infinite heights (fill no-data first)")
    ny, nx = h0.shape
    l = float(spacing)
    step = auto_dt(l, pipe_area, float(gravity)) if dt is None else float(dt)
    d = np.zeros_like(h0)
    if water is not None:
        w = np.asarray(water, np.float64)
        if w.shape != h0.shape or not (np.isfinite(w).all() and (w >= 0).all()):
            raise ErosionError("water", f"expected finite depths ≥ 0 of shape {h0.shape}")
        d[...] = w
    start_water = float(d.sum()) * l * l
    f = np.zeros((4, ny, nx))
    u = np.zeros_like(h0)
    v = np.zeros_like(h0)
    budget = np.zeros(7)
    with _threads(None if h0.size >= _PARALLEL_CELLS else 1):
        b, s, d = _run_parallel(h0.copy(), d, np.zeros_like(h0), f, u, v, int(steps),
                                int(steps if rain_steps is None else rain_steps), step, float(rain),
                                float(rain_variation), int(seed), 0.0 if pipe_area is None else float(pipe_area),
                                float(gravity), float(capacity), float(erode), float(deposit), float(evaporate),
                                math.sin(math.radians(float(min_tilt))), float(friction), boundary == "open",
                                advection == "flux", bool(conserve) and advection != "flux", l, budget)
    out64 = b + s  # what is still suspended settles where it is
    out = out64.astype(np.result_type(h.dtype, np.float32), copy=False)
    report = _volumes(h0, out, l, float(budget[3]), "pipe", int(steps))
    a = l * l
    return PipeErosionState(out, d, s, np.stack([u, v]), report, step, float(budget[0]) * a + start_water,
                            float(budget[1]) * a, float(budget[2]) * a, float(d.sum()) * a, float(budget[4]) * a,
                            float(budget[5]) * a, float(budget[6]) if steps else 0.0)


def pipe_erosion(surface, steps: int = 400, dt: float | None = None, rain: float = 0.002,
                 rain_variation: float = 0.0, rain_steps: int | None = None, seed: int = 0,
                 capacity: float = 0.01, erode: float = 0.5, deposit: float = 0.5, evaporate: float = 0.01,
                 min_tilt: float = 2.0, friction: float = 0.01, pipe_area: float | None = None,
                 gravity: float = 9.81,
                 boundary: str = "open", conserve: bool = True, spacing: float = 30.0,
                 advection: str = "flux"):
    """Virtual-pipe hydraulic erosion (Mei, Decaudin & Hu 2007): shallow water on the grid carries sediment.

    Parameters
    ----------
    surface : ndarray or Heightfield
        Heights in metres (a Heightfield brings its own spacing).
    steps : int
        Number of time steps.
    dt : float or None
        Seconds per step; None takes :func:`auto_dt` (half the flux update's stability bound).
    rain : float
        Rain rate in m/s on every cell.
    rain_variation : float
        0..1: each cell's rain each step is times ``1 + rain_variation·(2u − 1)``, ``u`` seeded by ``seed``.
    rain_steps : int or None
        It rains for the first ``rain_steps`` steps (default all), then the water drains and evaporates.
    capacity : float
        Kc in seconds: sediment capacity ``C = Kc·sin(tilt)·|v|`` metres.
    erode, deposit, evaporate : float
        Ks, Kd, Ke in 1/s (each times dt at most 1).
    min_tilt : float
        Degrees: the smallest tilt the capacity uses, so flat water still carries sediment.
    friction : float
        Chézy bed friction coefficient c_f (dimensionless; 0 is Mei et al.'s frictionless pipes).
    pipe_area : float or None
        A constant pipe cross-section A in m² (Mei et al.); default the wetted section spacing × depth.
    gravity : float
        m/s².
    boundary : {"open", "closed"}
        ``open``: water and its sediment drain off the edges (reported as outflow); ``closed``: nothing leaves.
    conserve : bool
        Apply the global mass fixer after each semi-Lagrangian advection (see the module docstring).
    advection : {"flux", "semi-lagrangian"}
        How the suspended sediment moves: with the pipes' water (each pipe takes the share of the load
        that it takes of the water: conservative; the default), or backtraced and sampled bilinearly
        (Mei et al.; leans on the mass fixer).
    spacing : float
        Grid spacing in metres, for arrays.

    Returns
    -------
    (surface, ErosionReport)
        The same kind as given; a Heightfield gets the report and the water budget appended to
        ``metadata["erosion"]``.

    Example
    -------
    >>> y, x = np.mgrid[0:32, 0:32]
    >>> out, rep = pipe_erosion(y * 3.0, steps=100, spacing=10.0)
    >>> rep.outflow > 0.0 and abs(rep.relative_drift) < 1e-9
    True
    """
    h, spacing, hf = _unwrap(surface, spacing)
    st = pipe_erosion_state(h, steps, dt, rain, rain_variation, rain_steps, seed, capacity, erode, deposit,
                            evaporate, min_tilt, friction, pipe_area, gravity, boundary, conserve, spacing,
                            advection=advection)
    if hf is None:
        return st.heights, st.report
    meta = dict(hf.metadata)
    meta["erosion"] = list(meta.get("erosion", [])) + [{**st.report.as_dict(), **st.as_dict()}]
    return Heightfield(st.heights, hf.spacing, hf.origin, hf.nodata, meta), st.report


# ---------------------------------------------------------------- spec section

@dataclass(frozen=True)
class PipeErosion:
    """Virtual-pipe hydraulic erosion (Mei, Decaudin & Hu 2007) after any terrain source: shallow water carves."""

    name: ClassVar[str] = "pipe"
    steps: int = field(default=400, metadata={"doc": "time steps"})
    dt: float | None = field(default=None, metadata={
        "doc": "seconds per step; default 0.5·sqrt(l³ / (4·A·g)) with A = pipe_area or spacing²"})
    rain: float = field(default=0.002, metadata={"doc": "rain rate in metres per second on every cell"})
    rain_variation: float = field(default=0.0, metadata={
        "doc": "0..1: per cell and step the rain is times 1 ± this, seeded"})
    rain_steps: int | None = field(default=None, metadata={"doc": "it rains for the first rain_steps steps "
                                                                  "(default all)"})
    seed: int = field(default=0, metadata={"doc": "seed of the rain's variation"})
    capacity: float = field(default=0.01, metadata={"doc": "Kc in seconds: capacity C = Kc·sin(tilt)·|v| metres"})
    erode: float = field(default=0.5, metadata={"doc": "Ks, 1/s: dissolving rate where C exceeds the load"})
    deposit: float = field(default=0.5, metadata={"doc": "Kd, 1/s: settling rate where the load exceeds C"})
    evaporate: float = field(default=0.01, metadata={"doc": "Ke, 1/s: fraction of the water evaporating"})
    min_tilt: float = field(default=2.0, metadata={"doc": "degrees: smallest tilt the capacity uses"})
    friction: float = field(default=0.01, metadata={"doc": "Chézy bed friction c_f (0: none, as in Mei et al.)"})
    pipe_area: float | None = field(default=None, metadata={"doc": "constant pipe cross-section in m² (Mei et al.); "
                                                                   "default the wetted section spacing × depth"})
    gravity: float = field(default=9.81, metadata={"doc": "m/s²"})
    boundary: Literal["open", "closed"] = field(default="open", metadata={
        "doc": "open: water and its sediment drain off the edges (outflow); closed: nothing leaves"})
    conserve: bool = field(default=True, metadata={
        "doc": "rescale the suspended sediment after each semi-Lagrangian advection so no mass drifts"})
    advection: Literal["flux", "semi-lagrangian"] = field(default="flux", metadata={
        "doc": "flux: with the pipes' water, conservative; semi-lagrangian: backtraced, bilinear (Mei et al.), "
               "needs the mass fixer"})

    def _args(self) -> tuple:
        return (self.steps, self.dt, self.rain, self.rain_variation, self.rain_steps, self.seed, self.capacity,
                self.erode, self.deposit, self.evaporate, self.min_tilt, self.friction, self.pipe_area,
                self.gravity, self.boundary)

    def validate(self) -> list[tuple[str, str]]:
        # spacing unknown here: a dt of None is checked against the rates when applied
        return _problems(lambda: _pipe_checks(*self._args(), 1.0, check_rates=self.dt is not None,
                                              advection=self.advection))

    def apply(self, hf: Heightfield) -> Heightfield:
        return pipe_erosion(hf, *self._args(), conserve=self.conserve, advection=self.advection)[0]
