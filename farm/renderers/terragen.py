"""Terragen adapter: being written (the class is registered so specs naming it validate)."""
from __future__ import annotations

from dataclasses import dataclass

from .errors import RenderError


@dataclass(frozen=True)
class TerragenRenderer:
    """Drives an external Terragen (not finished yet)."""

    def render(self, request) -> None:
        raise RenderError("the Terragen adapter is not finished yet", path=request.output)
