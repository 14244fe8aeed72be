"""Raster toolpaths for roughing and finishing: :func:`plan_milling` and the job it returns."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import TerrainParameterError
from ..heightfield import Heightfield
from .compensation import safe_tip
from .model import REFINE, sample_model
from .settings import MillSettings

__all__ = ["MillPass", "MillJob", "plan_milling"]


@dataclass(frozen=True, eq=False)
class MillPass:
    """One tool's pass: continuous cuts (each an (N, 3) array of X, Y, Z in mm, G-code frame)."""

    name: str
    tool_radius: float
    cuts: tuple[np.ndarray, ...]
    tool: str = "ball"  # "ball" (a ball end) or "vbit" (a V-shaped cutter of ``angle`` degrees, tool_radius at its top)
    angle: float | None = None

    def describe(self) -> str:
        """The cutter in words, as the G-code comments name it."""
        if self.tool == "vbit":
            return f"V-bit {self.angle:g} degrees, radius {self.tool_radius:g} mm"
        return f"ball-end radius {self.tool_radius:g} mm"

    def cutter(self) -> str:
        """The cutter as a tool change asks for it."""
        if self.tool == "vbit":
            return f"V-bit of {self.angle:g} degrees included angle, radius {self.tool_radius:g} mm"
        return f"ball-end cutter of radius {self.tool_radius:g} mm"


@dataclass(frozen=True, eq=False)
class MillJob:
    """A planned job: passes, the sampled surface it protects, placement and figures."""

    settings: MillSettings
    passes: tuple[MillPass, ...]
    surface: np.ndarray  # model surface in G-code Z (mm), [y, x] at the tool positions, from the model's SW corner
    steps: tuple[float, float]  # x, y distance between tool positions (mm)
    size: tuple[float, float, float]  # model x, y, relief (mm)
    scale: float  # mm of model per metre of terrain
    offset: tuple[float, float] = (0.0, 0.0)  # X, Y of the model's south-west corner on the block
    warnings: tuple[str, ...] = ()

    @property
    def resolution(self) -> float:
        """The larger of the two steps between tool positions (mm)."""
        return max(self.steps)

    @property
    def z_reference(self) -> str:
        """Where every tool's Z is set: ``"stock top"`` (an untouched margin) or ``"spoilboard"``."""
        return "stock top" if self.settings.margin > 0 else "spoilboard"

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
            "offset_mm": tuple(round(v, 3) for v in self.offset),
            "scale_mm_per_m": self.scale,
            "cuts": ncuts,
            "feed_length_mm": round(feed_len, 1),
            "deepest_z_mm": round(float(min(c[:, 2].min() for p in self.passes for c in p.cuts)), 3),
            "estimated_minutes": round(float(minutes), 1),
            "z_reference": self.z_reference,
        }

    def gcode(self) -> str:
        from .gcode import gcode_text

        return gcode_text(self)


def _raster(target: np.ndarray, steps: tuple[float, float], step_rows: int, top: float | None = None) -> list[np.ndarray]:
    """Zigzag lines along x every ``step_rows`` rows (and the last row), linked along the edges; returns cuts.

    ``top``: points at or above it cut nothing; lines entirely there are skipped,
    breaking the path into separate cuts. Coordinates from the model's south-west corner.
    """
    ny, nx = target.shape
    rx, ry = steps
    rows = list(range(0, ny, step_rows))
    if rows[-1] != ny - 1:
        rows.append(ny - 1)
    xs = np.arange(nx) * rx
    cuts: list[np.ndarray] = []
    current: list[np.ndarray] = []
    forward = True
    prev_row, end_col = None, 0
    for r in rows:
        line_z = target[r]
        if top is not None and np.all(line_z >= top - 1e-9):
            if current:
                cuts.append(np.concatenate(current))
                current = []
            prev_row = None
            continue
        order = slice(None) if forward else slice(None, None, -1)
        line = np.column_stack([xs[order], np.full(nx, r * ry), line_z[order]])
        if current and prev_row is not None:
            link_rows = np.arange(prev_row + 1, r)  # along the edge the last line ended at
            if link_rows.size:
                current.append(np.column_stack([np.full(link_rows.size, xs[end_col]), link_rows * ry, target[link_rows, end_col]]))
        current.append(line)
        prev_row, end_col = r, (nx - 1 if forward else 0)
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


def plan_milling(hf: Heightfield, settings: MillSettings | None = None, engrave=None) -> MillJob:
    """Plan roughing and finishing toolpaths that mill ``hf`` from a block, then engrave ``engrave``.

    ``engrave``: lines to engrave after finishing (see :mod:`.engrave`), (N, 2) arrays of x, y in the
    terrain's metres or a :class:`terrain.geo.Features`; the cutter is ``settings.engrave_*``.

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
    m = sample_model(hf, s)
    shape, steps = m.surface.shape, m.steps
    shift = np.array([m.offset[0], m.offset[1], 0.0])
    passes = []
    if s.roughing:
        rr = s.rough_radius
        tip = safe_tip(m.cell_max + s.allowance, rr, steps, REFINE, shape)
        step_rows = max(1, int(round((s.rough_stepover or rr) / steps[1])))
        cuts: list[np.ndarray] = []
        level, above = 0.0, 0.0
        floor = float(tip.min())
        while level > floor - 1e-9:
            level = max(level - s.stepdown, floor)
            layer = np.maximum(tip, level)
            cuts += _raster(layer, steps, step_rows, top=above)
            above = level
            if level <= floor:
                break
        passes.append(MillPass("roughing", rr, tuple(c + shift for c in cuts)))
    tip = safe_tip(m.cell_max, s.tool_radius, steps, REFINE, shape)
    step_rows = max(1, int(round(s.stepover / steps[1])))
    passes.append(MillPass("finishing", s.tool_radius, tuple(c + shift for c in _raster(tip, steps, step_rows))))
    if engrave is not None:
        from .engrave import engrave_pass

        cuts = [_simplify(c) for c in engrave_pass(hf, m, s, engrave, min(steps) / 2)]
        if cuts:
            passes.append(MillPass("engraving", s.engrave_radius, tuple(c + shift for c in cuts), s.engrave_tool,
                                   s.engrave_angle if s.engrave_tool == "vbit" else None))
    return MillJob(s, tuple(passes), m.surface, steps, m.size, m.scale, m.offset, m.warnings)


def write_gcode(path: str | os.PathLike, job: MillJob) -> None:
    """Write the job's G-code atomically."""
    from ..formats._atomic import atomic_write_text

    atomic_write_text(path, job.gcode())
