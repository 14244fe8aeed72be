"""What ``read_info`` returns: a file's size, spacing and height range."""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["HeightfieldInfo"]


@dataclass(frozen=True)
class HeightfieldInfo:
    """Summary of a heightfield file.

    ``shape`` is (rows, columns) = (ny, nx); ``height_range`` is (min, max) in
    metres over the points that have data; ``extra`` holds format-specific
    details (e.g. a .ter file's HeightScale and BaseHeight).
    """

    path: str
    format: str
    shape: tuple[int, int]
    spacing: float
    origin: tuple[float, float]
    height_range: tuple[float, float]
    extra: dict = field(default_factory=dict)

    def describe(self) -> str:
        """Human-readable lines, as ``farm terrain info`` prints them."""
        ny, nx = self.shape
        lo, hi = self.height_range
        lines = [
            f"file      {self.path}",
            f"format    {self.format}",
            f"size      {nx} x {ny} points (columns x rows)",
            f"spacing   {self.spacing:g} m",
            f"origin    ({self.origin[0]:g}, {self.origin[1]:g}) m",
            f"extent    {(nx - 1) * self.spacing:g} x {(ny - 1) * self.spacing:g} m",
            f"heights   {lo:.3f} .. {hi:.3f} m",
        ]
        lines += [f"{k:<9} {v}" for k, v in self.extra.items()]
        return "\n".join(lines)
