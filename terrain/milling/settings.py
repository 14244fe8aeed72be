"""What to mill and how: :class:`MillSettings`."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

__all__ = ["MillSettings", "NODATA_CHOICES", "ENGRAVE_TOOLS"]

NODATA_CHOICES = ("refuse", "fill", "skip")
ENGRAVE_TOOLS = ("vbit", "ball")


@dataclass(frozen=True)
class MillSettings:
    """What to mill and how (all lengths in millimetres, feeds in mm/min)."""

    stock: tuple[float, float, float] = field(default=(150.0, 150.0, 40.0), metadata={"doc": "Block size x, y, z in mm (measure it: Z is referenced from the spoilboard)."})
    exaggeration: float = field(default=1.0, metadata={"doc": "Vertical exaggeration (1 = true scale)."})
    base: float = field(default=5.0, metadata={"doc": "Material left under the lowest terrain point, mm."})
    tool_radius: float = field(default=1.5, metadata={"doc": "Finishing ball-end cutter radius, mm."})
    rough_tool_radius: float | None = field(default=None, metadata={"doc": "Roughing ball-end radius, mm (default: 2 × tool_radius)."})
    stepover: float = field(default=0.5, metadata={"doc": "Distance between finishing raster lines, mm."})
    rough_stepover: float | None = field(default=None, metadata={"doc": "Distance between roughing lines, mm (default: the roughing radius)."})
    stepdown: float = field(default=3.0, metadata={"doc": "Depth of each roughing layer, mm."})
    allowance: float = field(default=0.5, metadata={"doc": "Material the roughing pass leaves above the surface, mm."})
    safe_height: float = field(default=5.0, metadata={"doc": "Height above the stock top for rapid moves, mm."})
    resolution: float = field(default=0.2, metadata={"doc": "Sampling step of the surface and the toolpath, mm (at most; fitted to the model's width and depth)."})
    feed: float = field(default=1200.0, metadata={"doc": "Cutting feed, mm/min."})
    plunge_feed: float = field(default=300.0, metadata={"doc": "Plunge feed, mm/min."})
    spindle: float = field(default=18000.0, metadata={"doc": "Spindle speed, rpm."})
    roughing: bool = field(default=True, metadata={"doc": "Run the roughing pass before finishing."})
    nodata: Literal["refuse", "fill", "skip"] = field(default="refuse", metadata={
        "doc": "Terrain cells without a height: refuse (an error), fill (a smooth membrane over each hole) "
               "or skip (leave the stock standing there)."})
    margin: float = field(default=0.0, metadata={
        "doc": "Stock top left untouched on every side, mm, to set every tool's Z0 on (0: the model fills the "
               "block and every tool is set on the spoilboard)."})
    engrave_tool: Literal["vbit", "ball"] = field(default="vbit", metadata={
        "doc": "Cutter that engraves draped lines (roads, rivers) after finishing: vbit (a V-shaped cutter, "
               "engrave_angle) or ball (a ball-end of engrave_radius)."})
    engrave_depth: float = field(default=0.3, metadata={"doc": "Depth of the engraved groove below the model surface, mm."})
    engrave_radius: float = field(default=1.5, metadata={
        "doc": "Engraving cutter radius, mm: the ball's, or the V-bit's at the top of its cone."})
    engrave_angle: float = field(default=60.0, metadata={"doc": "V-bit included angle, degrees (60 and 90 are common)."})

    @property
    def rough_radius(self) -> float:
        return self.rough_tool_radius if self.rough_tool_radius is not None else 2.0 * self.tool_radius

    @property
    def widest_radius(self) -> float:
        """The largest ball the job uses: how far beyond the model's edge a cut reaches."""
        return max(self.tool_radius, self.rough_radius) if self.roughing else self.tool_radius

    def validate(self) -> list[tuple[str, str]]:
        out = []
        stock_ok = len(self.stock) == 3 and all(s > 0 for s in self.stock)
        if not stock_ok:
            out.append(("stock", f"expected three positive sizes in mm, got {self.stock}"))
        for name in ("exaggeration", "tool_radius", "stepover", "stepdown", "resolution", "feed", "plunge_feed"):
            if not getattr(self, name) > 0:
                out.append((name, f"must be positive, got {getattr(self, name)}"))
        for name in ("base", "allowance", "safe_height", "margin"):
            if not getattr(self, name) >= 0:
                out.append((name, f"must be ≥ 0, got {getattr(self, name)}"))
        if self.rough_tool_radius is not None and not self.rough_tool_radius > 0:
            out.append(("rough_tool_radius", f"must be positive, got {self.rough_tool_radius}"))
        if self.rough_stepover is not None and not self.rough_stepover > 0:
            out.append(("rough_stepover", f"must be positive, got {self.rough_stepover}"))
        if self.tool_radius > 0 and self.stepover > 2 * self.tool_radius:
            out.append(("stepover", f"{self.stepover} mm is wider than the cutter ({2 * self.tool_radius} mm)"))
        if self.nodata not in NODATA_CHOICES:
            out.append(("nodata", f"expected one of {', '.join(NODATA_CHOICES)}, got {self.nodata!r}"))
        out += self._engrave_problems()
        if stock_ok and self.margin > 0 and self.tool_radius > 0 and self.rough_radius > 0:
            room = min(self.stock[:2]) - 2 * (self.margin + self.widest_radius)
            if not room > 0:
                out.append(("margin", f"{self.margin:g} mm on every side plus the {self.widest_radius:g} mm reach of the "
                                      f"widest ball leaves no room for the model on a {self.stock[0]:g} × {self.stock[1]:g} mm block"))
        return out

    def engrave_width(self) -> float:
        """Half-width of the engraved groove on a level surface, mm."""
        d, r = self.engrave_depth, self.engrave_radius
        if self.engrave_tool == "ball":
            return math.sqrt(max(r * r - (r - d) ** 2, 0.0))
        return d * math.tan(math.radians(self.engrave_angle) / 2)

    def _engrave_problems(self) -> list[tuple[str, str]]:
        out = []
        if self.engrave_tool not in ENGRAVE_TOOLS:
            out.append(("engrave_tool", f"expected one of {', '.join(ENGRAVE_TOOLS)}, got {self.engrave_tool!r}"))
            return out
        for name in ("engrave_depth", "engrave_radius"):
            if not getattr(self, name) > 0:
                out.append((name, f"must be positive, got {getattr(self, name)}"))
        if not 0 < self.engrave_angle < 180:
            out.append(("engrave_angle", f"expected an included angle between 0 and 180 degrees, got {self.engrave_angle}"))
        if out:
            return out
        if self.engrave_tool == "ball" and self.engrave_depth > self.engrave_radius:
            out.append(("engrave_depth", f"{self.engrave_depth:g} mm is deeper than the {self.engrave_radius:g} mm ball's "
                                         f"radius: its shank would cut"))
        if self.engrave_tool == "vbit":
            cone = self.engrave_radius / math.tan(math.radians(self.engrave_angle) / 2)
            if self.engrave_depth > cone:
                out.append(("engrave_depth", f"{self.engrave_depth:g} mm is deeper than the V-bit's {cone:.3g} mm cone "
                                             f"(radius {self.engrave_radius:g} mm, {self.engrave_angle:g}°): its shank would cut"))
        return out
