"""Thermal (talus) and hydraulic (droplet) erosion, seeded, in numba, with the mass bookkept.

Both work on heights in metres with the grid spacing, so a talus angle is a
real angle and a slope a real slope. Each returns the eroded surface and an
:class:`ErosionReport`: the volume before and after, the volume carried off
the grid's edges (droplets that run off the map take their sediment with them)
and the drift — what is left unexplained, float rounding only, reported so
that it can be checked.

Example
-------
>>> import numpy as np
>>> h = np.zeros((16, 16)); h[8, 8] = 50.0
>>> out, rep = thermal_erosion(h, iterations=20, talus_angle=30.0, spacing=1.0)
>>> out[8, 8] < 50.0 and abs(rep.relative_drift) < 1e-9
True
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numba
import numpy as np

from .errors import TerrainParameterError
from .heightfield import Heightfield

__all__ = ["ErosionError", "ErosionReport", "thermal_erosion", "hydraulic_erosion",
           "ThermalErosion", "HydraulicErosion"]


class ErosionError(TerrainParameterError):
    """An erosion parameter is out of range; ``parameter`` (also ``name``) names it."""

    def __init__(self, parameter: str, message: str):
        super().__init__(parameter, message)
        self.parameter = parameter

    def __reduce__(self):
        return (type(self), (self.parameter, self.message))


@dataclass(frozen=True)
class ErosionReport:
    """What an erosion run did to the terrain's volume (m³ above the initial minimum height)."""

    method: str
    steps: int
    volume_before: float
    volume_after: float
    outflow: float
    drift: float

    @property
    def relative_drift(self) -> float:
        """drift / volume_before: the unexplained change of volume (0 in exact arithmetic)."""
        return self.drift / self.volume_before if self.volume_before > 0 else 0.0

    def as_dict(self) -> dict:
        return {**asdict(self), "relative_drift": self.relative_drift}


def _volumes(h0: np.ndarray, h1: np.ndarray, spacing: float, outflow: float, method: str, steps: int):
    base = float(h0.min())
    area = spacing * spacing
    v0 = float(np.sum(h0 - base, dtype=np.float64)) * area
    v1 = float(np.sum(np.asarray(h1, np.float64) - base, dtype=np.float64)) * area
    out = outflow * area
    return ErosionReport(method, steps, v0, v1, out, v1 - v0 + out)


def _unwrap(surface, spacing):
    if isinstance(surface, Heightfield):
        return surface.heights, surface.spacing, surface
    arr = np.asarray(surface)
    if arr.ndim != 2 or min(arr.shape) < 2:
        raise ErosionError("heights", f"expected a 2-D array of at least 2×2, got shape {arr.shape}")
    return arr, float(spacing), None


def _check(name: str, value, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ErosionError(name, f"expected a number, got {value!r}") from None
    ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
        raise ErosionError(name, f"expected a value in {lb}{lo:g}, {hi:g}{rb}, got {value!r}")


# ---------------------------------------------------------------- thermal

_DI = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
_DJ = np.array([-1, -1, -1, 0, 0, 1, 1, 1])


@numba.njit(cache=True, inline="always")
def _shed_row(h, flow, j, talus, rate):
    ny, nx = h.shape
    diag = talus * 1.4142135623730951
    for i in range(nx):
        hc = h[j, i]
        total = 0.0
        big = 0.0
        for k in range(8):
            jj = j + _DJ[k]
            ii = i + _DI[k]
            e = 0.0
            if 0 <= jj < ny and 0 <= ii < nx:
                e = hc - h[jj, ii] - (diag if (k == 0 or k == 2 or k == 5 or k == 7) else talus)
                if e > 0.0:
                    total += e
                    big = max(big, e)
                else:
                    e = 0.0
            flow[j, i, k] = e
        if total > 0.0:
            # move half the largest excess (times rate) so two cells never swap places
            scale = rate * 0.5 * big / total
            for k in range(8):
                flow[j, i, k] *= scale


@numba.njit(cache=True, inline="always")
def _gather_row(h, out, flow, j):
    ny, nx = h.shape
    for i in range(nx):
        acc = h[j, i]
        for k in range(8):
            acc -= flow[j, i, k]
            jj = j - _DJ[k]
            ii = i - _DI[k]
            if 0 <= jj < ny and 0 <= ii < nx:
                acc += flow[jj, ii, k]  # the neighbour whose direction k points here
        out[j, i] = acc


@numba.njit(cache=True, parallel=True)
def _thermal_step_parallel(h, out, flow, talus, rate):
    """Two passes so the result does not depend on the order cells are visited: outflows, then gathers."""
    for j in numba.prange(h.shape[0]):
        _shed_row(h, flow, j, talus, rate)
    for j in numba.prange(h.shape[0]):
        _gather_row(h, out, flow, j)


@numba.njit(cache=True)
def _thermal_serial(h, out, flow, talus, rate, iterations):
    """All iterations in one call: small grids, where waking threads twice per step costs more than it saves."""
    for _ in range(iterations):
        for j in range(h.shape[0]):
            _shed_row(h, flow, j, talus, rate)
        for j in range(h.shape[0]):
            _gather_row(h, out, flow, j)
        h, out = out, h
    return h


_PARALLEL_CELLS = 1 << 18  # from 512² up, threads pay for themselves


def _thermal_checks(iterations, talus_angle, rate, spacing) -> None:
    _check("iterations", iterations, 0, math.inf)
    _check("talus_angle", talus_angle, 0.0, 90.0, hi_open=True)
    _check("rate", rate, 0.0, 1.0, lo_open=True)
    _check("spacing", spacing, 0.0, math.inf, lo_open=True, hi_open=True)


def thermal_erosion(surface, iterations: int = 50, talus_angle: float = 35.0, rate: float = 0.5,
                    spacing: float = 30.0):
    """Talus erosion: material slides from every slope steeper than ``talus_angle`` to its neighbours.

    Parameters
    ----------
    surface : ndarray or Heightfield
        Heights in metres (a Heightfield brings its own spacing).
    iterations : int
        Number of relaxation steps.
    talus_angle : float
        Angle of repose in degrees; steeper slopes shed material.
    rate : float
        Fraction in (0, 1] of the excess moved per step.
    spacing : float
        Grid spacing in metres, for arrays.

    Returns
    -------
    (surface, ErosionReport)
        The same kind as given; volume is conserved to float rounding.

    Example
    -------
    >>> out, rep = thermal_erosion(np.eye(8) * 100, iterations=5, spacing=10.0)
    >>> rep.outflow
    0.0
    """
    h, spacing, hf = _unwrap(surface, spacing)
    _thermal_checks(iterations, talus_angle, rate, spacing)
    h0 = np.ascontiguousarray(h, dtype=np.float64)
    cur = h0.copy()
    nxt = np.empty_like(cur)
    flow = np.empty(cur.shape + (8,))
    talus = math.tan(math.radians(talus_angle)) * spacing
    if cur.size < _PARALLEL_CELLS:
        cur = _thermal_serial(cur, nxt, flow, talus, float(rate), int(iterations))
    else:
        for _ in range(int(iterations)):
            _thermal_step_parallel(cur, nxt, flow, talus, float(rate))
            cur, nxt = nxt, cur
    out = cur.astype(np.result_type(h.dtype, np.float32), copy=False)
    report = _volumes(h0, out, spacing, 0.0, "thermal", int(iterations))
    return (_wrap(hf, out, report), report)


def _wrap(hf, out, report):
    if hf is None:
        return out
    meta = dict(hf.metadata)
    meta["erosion"] = list(meta.get("erosion", [])) + [report.as_dict()]
    return Heightfield(out, hf.spacing, hf.origin, hf.nodata, meta)


# ---------------------------------------------------------------- hydraulic (droplets)

@numba.njit(cache=True, inline="always")
def _height_grad(h, x, y):
    i = int(x)
    j = int(y)
    u = x - i
    v = y - j
    a = h[j, i]
    b = h[j, i + 1]
    c = h[j + 1, i]
    d = h[j + 1, i + 1]
    gx = (b - a) * (1 - v) + (d - c) * v
    gy = (c - a) * (1 - u) + (d - b) * u
    return a * (1 - u) * (1 - v) + b * u * (1 - v) + c * (1 - u) * v + d * u * v, gx, gy


@numba.njit(cache=True)
def _droplets(h, starts, brush_di, brush_dj, brush_w, inertia, capacity, min_slope, erode, deposit,
              evaporate, gravity, max_steps):
    """Serial on purpose: droplets interact through the surface, and a fixed order keeps runs seeded."""
    ny, nx = h.shape
    outflow = 0.0
    for n in range(starts.shape[0]):
        x = starts[n, 0]
        y = starts[n, 1]
        dx = 0.0
        dy = 0.0
        speed = 1.0
        water = 1.0
        sediment = 0.0
        for _ in range(max_steps):
            i = int(x)
            j = int(y)
            u = x - i
            v = y - j
            z, gx, gy = _height_grad(h, x, y)
            dx = dx * inertia - gx * (1 - inertia)
            dy = dy * inertia - gy * (1 - inertia)
            norm = math.sqrt(dx * dx + dy * dy)
            if norm == 0.0:
                break  # a flat pit: the sediment stays here (deposited below)
            dx /= norm
            dy /= norm
            x += dx
            y += dy
            if not (0.0 <= x < nx - 1 and 0.0 <= y < ny - 1):
                outflow += sediment  # ran off the map with its load
                sediment = 0.0
                break
            znew, _, _ = _height_grad(h, x, y)
            dz = znew - z
            cap = max(-dz, min_slope) * speed * water * capacity
            if sediment > cap or dz > 0.0:
                amount = min(dz, sediment) if dz > 0.0 else (sediment - cap) * deposit
                sediment -= amount
                h[j, i] += amount * (1 - u) * (1 - v)
                h[j, i + 1] += amount * u * (1 - v)
                h[j + 1, i] += amount * (1 - u) * v
                h[j + 1, i + 1] += amount * u * v
            else:
                amount = min((cap - sediment) * erode, -dz)
                wsum = 0.0
                for k in range(brush_w.shape[0]):
                    jj = j + brush_dj[k]
                    ii = i + brush_di[k]
                    if 0 <= jj < ny and 0 <= ii < nx:
                        wsum += brush_w[k]
                for k in range(brush_w.shape[0]):
                    jj = j + brush_dj[k]
                    ii = i + brush_di[k]
                    if 0 <= jj < ny and 0 <= ii < nx:
                        take = amount * brush_w[k] / wsum
                        h[jj, ii] -= take
                        sediment += take
            speed = math.sqrt(max(0.0, speed * speed - dz * gravity))
            water *= 1.0 - evaporate
        if sediment > 0.0:
            # the droplet dries up on the map: its load stays where it ends, so no mass vanishes
            i = min(int(x), nx - 2)
            j = min(int(y), ny - 2)
            u = min(max(x - i, 0.0), 1.0)
            v = min(max(y - j, 0.0), 1.0)
            h[j, i] += sediment * (1 - u) * (1 - v)
            h[j, i + 1] += sediment * u * (1 - v)
            h[j + 1, i] += sediment * (1 - u) * v
            h[j + 1, i + 1] += sediment * u * v
    return outflow


def _hydraulic_checks(droplets, radius, spacing, inertia, capacity, min_slope, erode, deposit, evaporate, gravity,
                      max_steps) -> None:
    _check("droplets", droplets, 0, math.inf)
    _check("radius", radius, 0, 64)
    _check("spacing", spacing, 0.0, math.inf, lo_open=True, hi_open=True)
    for name, val in (("inertia", inertia), ("erode", erode), ("deposit", deposit), ("evaporate", evaporate)):
        _check(name, val, 0.0, 1.0, hi_open=(name == "inertia"))
    for name, val in (("capacity", capacity), ("min_slope", min_slope), ("gravity", gravity)):
        _check(name, val, 0.0, math.inf, hi_open=True)
    _check("max_steps", max_steps, 1, 100_000)


def hydraulic_erosion(surface, droplets: int = 50_000, seed: int = 0, spacing: float = 30.0,
                      radius: int = 3, inertia: float = 0.05, capacity: float = 4.0, min_slope: float = 0.01,
                      erode: float = 0.3, deposit: float = 0.3, evaporate: float = 0.01, gravity: float = 4.0,
                      max_steps: int = 30):
    """Droplet erosion: seeded raindrops run downhill, pick up sediment where they speed up, drop it where they slow.

    The model is the widely used particle scheme (Beyer 2015; Lague's
    implementation), run in grid units with heights divided by the spacing so
    that slopes are real slopes. Sediment left in a droplet when it dries up is
    deposited where it stops; sediment of droplets that run off the grid is
    reported as ``outflow``.

    Parameters
    ----------
    surface : ndarray or Heightfield
    droplets : int
        Number of drops; the starting points come from ``numpy.random.default_rng(seed)``.
    radius : int
        Erosion brush radius in cells.
    inertia, capacity, min_slope, erode, deposit, evaporate, gravity, max_steps
        The scheme's usual parameters.

    Returns
    -------
    (surface, ErosionReport)

    Example
    -------
    >>> y, x = np.mgrid[0:32, 0:32]
    >>> out, rep = hydraulic_erosion((x + y) * 3.0, droplets=200, seed=1, spacing=1.0)
    >>> abs(rep.relative_drift) < 1e-9
    True
    """
    h, spacing, hf = _unwrap(surface, spacing)
    _hydraulic_checks(droplets, radius, spacing, inertia, capacity, min_slope, erode, deposit, evaporate, gravity,
                      max_steps)
    ny, nx = h.shape
    h0 = np.ascontiguousarray(h, dtype=np.float64)
    work = h0 / spacing
    rng = np.random.default_rng(seed)
    starts = rng.random((int(droplets), 2)) * [nx - 1, ny - 1]
    r = int(radius)
    dj, di = np.mgrid[-r:r + 1, -r:r + 1]
    w = np.maximum(0.0, r + 1e-9 - np.hypot(di, dj)) if r > 0 else np.ones_like(di, float)
    keep = w > 0
    outflow = _droplets(work, starts, di[keep].astype(np.int64), dj[keep].astype(np.int64), w[keep] / w[keep].sum(),
                        float(inertia), float(capacity), float(min_slope), float(erode), float(deposit),
                        float(evaporate), float(gravity), int(max_steps))
    out64 = work * spacing
    out = out64.astype(np.result_type(h.dtype, np.float32), copy=False)
    report = _volumes(h0, out, spacing, outflow * spacing, "hydraulic", int(droplets))
    return (_wrap(hf, out, report), report)


# ---------------------------------------------------------------- spec sections

@dataclass(frozen=True)
class ThermalErosion:
    """Thermal (talus) erosion after any terrain source: material slides off slopes steeper than the talus angle."""

    name: ClassVar[str] = "thermal"
    iterations: int = field(default=50, metadata={"doc": "relaxation steps"})
    talus_angle: float = field(default=35.0, metadata={"doc": "angle of repose in degrees; steeper slopes shed"})
    rate: float = field(default=0.5, metadata={"doc": "fraction (0, 1] of the excess moved per step"})

    def validate(self) -> list[tuple[str, str]]:
        return _problems(lambda: _thermal_checks(self.iterations, self.talus_angle, self.rate, 1.0))

    def apply(self, hf: Heightfield) -> Heightfield:
        return thermal_erosion(hf, self.iterations, self.talus_angle, self.rate)[0]


@dataclass(frozen=True)
class HydraulicErosion:
    """Hydraulic (droplet) erosion, a step after any terrain source: seeded raindrops carve and deposit."""

    name: ClassVar[str] = "hydraulic"
    droplets: int = field(default=50_000, metadata={"doc": "number of raindrops"})
    seed: int = field(default=0, metadata={"doc": "seed of the drops' starting points"})
    radius: int = field(default=3, metadata={"doc": "erosion brush radius in cells"})
    inertia: float = field(default=0.05, metadata={"doc": "how much a drop keeps its direction, [0, 1)"})
    capacity: float = field(default=4.0, metadata={"doc": "sediment a drop can carry per unit slope·speed·water"})
    erode: float = field(default=0.3, metadata={"doc": "fraction of free capacity taken per step"})
    deposit: float = field(default=0.3, metadata={"doc": "fraction of excess sediment dropped per step"})
    evaporate: float = field(default=0.01, metadata={"doc": "fraction of water lost per step"})
    max_steps: int = field(default=30, metadata={"doc": "steps a drop lives at most"})

    def validate(self) -> list[tuple[str, str]]:
        return _problems(lambda: _hydraulic_checks(
            self.droplets, self.radius, 1.0, self.inertia, self.capacity, 0.01, self.erode, self.deposit,
            self.evaporate, 4.0, self.max_steps))

    def apply(self, hf: Heightfield) -> Heightfield:
        return hydraulic_erosion(hf, self.droplets, self.seed, hf.spacing, self.radius, self.inertia,
                                 self.capacity, 0.01, self.erode, self.deposit, self.evaporate, 4.0,
                                 self.max_steps)[0]


def _problems(check) -> list[tuple[str, str]]:
    try:
        check()
    except ErosionError as exc:
        return [(exc.parameter, exc.message)]
    return []
