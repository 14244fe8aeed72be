"""The built-in renderer's settings: the job spec's ``render:`` options, their checks, and the render entry points.

This module imports no numba and no OpenImageIO, so ``farm validate`` and the
planner can build and check the settings cheaply; ``render`` and
``render_layers`` import the kernels (:mod:`.renderer`) the first time they run.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Literal

from terrain.geo.features import Overlay

from .clouds import Clouds
from .detail import Detail
from .styles import Style

if TYPE_CHECKING:
    import numpy as np

    from ..request import RenderRequest

__all__ = ["BuiltinRenderer"]


@dataclass(frozen=True)
class BuiltinRenderer:
    """Ray-cast heightfield renderer: sun with cast shadows, analytic sky, haze, materials by height and slope.

    The settings are light (no numba): validating a spec imports only this
    module; the render methods import the kernels on first use.

    Example
    -------
    >>> r = BuiltinRenderer(samples=4, sun_elevation=15.0)
    >>> r.validate()
    []
    >>> sorted(BuiltinRenderer.PASSES)
    ['alpha', 'coverage', 'depth', 'normal', 'rgb']
    """

    #: The passes a job may ask of this renderer (``render.passes``; alpha is the frame's own matte).
    PASSES: ClassVar[frozenset[str]] = frozenset({"rgb", "alpha", "coverage", "depth", "normal"})
    #: It traces per-pixel rays (``projections.rays.RayCamera``: ODS images, motion blur), not only pinholes.
    RAYS: ClassVar[bool] = True

    samples: int = field(default=1, metadata={"doc": "samples per pixel (antialiasing); 1 traces the pixel centre only"})
    adaptive: bool = field(default=True, metadata={"doc": "trace the extra samples only where a pixel differs from its neighbours (edges, silhouettes, texture)"})
    contrast: float = field(default=0.02, metadata={"doc": "with adaptive sampling: the tone difference (about display units) that counts as an edge"})
    shutter: float = field(default=0.0, metadata={"doc": "motion blur: the time the shutter is open, a fraction of the frame interval (0 to 1, centred on the frame); each of a pixel's samples sees the camera at its own time on the keyframe path, so it needs samples >= 3 (8 or more for a smooth streak); 0: no blur"})
    sun_heading: float = field(default=150.0, metadata={"doc": "direction the sunlight comes from, degrees clockwise from north"})
    sun_elevation: float = field(default=30.0, metadata={"doc": "sun's height above the horizon in degrees (a script's SunDir overrides both)"})
    sun_intensity: float = field(default=2.2, metadata={"doc": "brightness of a white surface facing the sun (linear units)"})
    sun_size: float = field(default=0.53, metadata={"doc": "apparent diameter of the sun disc in degrees"})
    turbidity: float = field(default=3.0, metadata={"doc": "haziness of the sky model (Preetham), 2 clear to 10 hazy"})
    haze_distance: float | None = field(default=30000.0, metadata={"doc": "metres after which haze hides 95% of the ground at the terrain's lowest altitude; null for no haze"})
    haze_height: float = field(default=2000.0, metadata={"doc": "scale height of the haze in metres (it thins by e per this much altitude)"})
    shadows: bool = field(default=True, metadata={"doc": "cast shadows from the sun"})
    shadow_bounds: bool = field(default=True, metadata={"doc": "end shadow rays early with per-terrain height bounds swept along the sun direction (built once per terrain and sun; the same shadows); false walks every shadow ray in full"})
    water_level: float | None = field(default=None, metadata={"doc": "altitude in metres of a water plane that reflects the sky and terrain; null for none"})
    snow_line: float | None = field(default=None, metadata={"doc": "altitude in metres above which flat ground is snow; null: 85% up the terrain's height range"})
    rock_slope: float = field(default=38.0, metadata={"doc": "slope in degrees above which ground is bare rock"})
    beach: float = field(default=6.0, metadata={"doc": "height in metres of the sandy shore above the water level"})
    colormap: str | None = field(default=None, metadata={"doc": "image draped over the whole terrain (north at the top) instead of the materials", "path": True})
    water_mask: str | None = field(default=None, metadata={"doc": "image over the whole terrain (north at the top), white where rivers and lakes lie on the ground; they reflect like the water plane", "path": True})
    surroundings: Literal["ground", "sky"] = field(default="ground", metadata={"doc": "what lies beyond the terrain's edges: 'ground' (level ground at its lowest point, or the sea at water_level) or 'sky'"})
    exposure: float = field(default=1.0, metadata={"doc": "multiplies all light before output"})
    half: bool = field(default=False, metadata={"doc": "write the EXR as half floats (half the size; depth then keeps only about 3 significant digits)"})
    alpha: bool = field(default=False, metadata={"doc": "outside a job: add the terrain coverage (0 for sky) as alpha to PNG and TIFF output; a job chooses with render.passes instead"})
    overlays: tuple[Overlay, ...] = field(default=(), metadata={"doc": "vector files (roads, rivers, lakes, labelled points) drawn on the terrain's surface: lines antialiased and hidden behind hills, polygons filled, point labels facing the camera; reprojected with the terrain's georeference (local coordinates when it has none)"})
    orthophoto: str | None = field(default=None, metadata={"doc": "a georeferenced RGB GeoTIFF used as the ground colour instead of the materials (reprojected onto the terrain's grid once per terrain)", "path": True})
    style: Style = field(default_factory=Style, metadata={"doc": "render style: hypsometric tint, contours, terraces, the mesh at a level of detail"})
    earth_curvature: bool = field(default=False, metadata={"doc": "lower the ground by d²/2R (R = 6 371 km) with its distance d from the camera's ground point, as the Earth's curvature does on long views"})
    show_filled: bool = field(default=False, metadata={"doc": "tint the cells a DEM reader filled (voids), where the terrain records them"})
    detail: Detail | None = field(default=None, metadata={"doc": "fractal sub-cell detail added at render time (rock and ground texture up close, fading with distance); null: none"})
    clouds: Clouds | None = field(default=None, metadata={"doc": "a cloud deck with shadows on the ground, moved by a script's CloudPos/CloudVel; null: none"})

    def validate(self) -> list[tuple[str, str]]:
        problems = []
        if self.contrast < 0:
            problems.append(("contrast", f"expected a non-negative tone difference, got {self.contrast}"))
        if not 1 <= self.samples <= 256:
            problems.append(("samples", f"expected 1 to 256 samples per pixel, got {self.samples}"))
        if not 0.0 <= self.shutter <= 1.0:
            problems.append(("shutter", f"expected a fraction of the frame interval from 0 to 1, got {self.shutter}"))
        elif self.shutter > 0.0 and self.samples < 3:  # sample 0 at the frame's time, the others over the shutter
            problems.append(("shutter", f"motion blur spreads a pixel's samples over the shutter (the first at the "
                                        f"frame's own time): it needs samples >= 3 (8 or more for a smooth streak), "
                                        f"got samples {self.samples}"))
        elif self.shutter > 0.0 and self.earth_curvature:
            problems.append(("shutter", "motion blur traces per-pixel rays, which do not curve the ground yet: "
                                        "give shutter 0 or earth_curvature false"))
        elif self.shutter > 0.0 and any(getattr(getattr(o, "style", None), "label", None) for o in self.overlays):
            problems.append(("shutter", "motion blur traces per-pixel rays, which do not draw point labels yet: "
                                        "give shutter 0 or overlays without style.label"))
        if not -90.0 <= self.sun_elevation <= 90.0:
            problems.append(("sun_elevation", f"expected -90 to 90 degrees, got {self.sun_elevation}"))
        for name in ("sun_intensity", "exposure"):
            if getattr(self, name) < 0:
                problems.append((name, f"expected a non-negative number, got {getattr(self, name)}"))
        if not 0.0 < self.sun_size < 20.0:
            problems.append(("sun_size", f"expected 0 to 20 degrees, got {self.sun_size}"))
        if not 1.7 <= self.turbidity <= 10.0:
            problems.append(("turbidity", f"expected 1.7 to 10, got {self.turbidity}"))
        if self.haze_distance is not None and self.haze_distance <= 0:
            problems.append(("haze_distance", f"expected a positive distance in metres or null, got {self.haze_distance}"))
        if self.haze_height <= 0:
            problems.append(("haze_height", f"expected a positive height in metres, got {self.haze_height}"))
        if not 0.0 < self.rock_slope < 90.0:
            problems.append(("rock_slope", f"expected 0 to 90 degrees, got {self.rock_slope}"))
        for name in ("colormap", "water_mask", "orthophoto"):
            value = getattr(self, name)
            if value is not None and not os.path.exists(value):
                problems.append((name, f"no such file: {value}"))
        if self.orthophoto is not None and self.colormap is not None:
            problems.append(("orthophoto", "an orthophoto and a colormap both colour the ground: give one"))
        if self.orthophoto is not None and os.path.splitext(self.orthophoto)[1].lower() not in (".tif", ".tiff"):
            problems.append(("orthophoto", f"expected a georeferenced GeoTIFF (.tif, .tiff), got {self.orthophoto}"))
        style = self.style if isinstance(self.style, Style) else None
        if style is not None:
            problems += [(f"style.{name}", message) for name, message in style.validate()]
            if style.hypsometric is not None and (self.orthophoto or self.colormap):
                problems.append(("style.hypsometric", "a hypsometric tint colours the ground, as the "
                                                      f"{'orthophoto' if self.orthophoto else 'colormap'} does: give one"))
        for i, overlay in enumerate(self.overlays if isinstance(self.overlays, tuple) else ()):
            if isinstance(overlay, Overlay):
                problems += [(f"overlays[{i}].{name}", message) for name, message in overlay.validate()]
        for name in ("detail", "clouds"):  # sub-cell detail (detail.py), the cloud deck (clouds.py)
            value = getattr(self, name)
            if value is not None and hasattr(value, "validate"):
                problems += [(f"{name}.{field_}", message) for field_, message in value.validate()]
        return problems

    def inputs(self) -> tuple[str, ...]:
        """The files rendering reads besides the terrain (colour map, water mask, orthophoto, overlays), for a
        planner's task inputs: a changed file renders again."""
        files = [p for p in (self.colormap, self.water_mask, self.orthophoto) if p]
        for overlay in self.overlays:
            files += overlay.inputs()
        return tuple(files)

    @staticmethod
    def prepare() -> None:
        """Called once by the farm before it starts local workers: compile the kernels into numba's cache."""
        from .renderer import warm_up

        warm_up()

    def render(self, request: RenderRequest) -> None:
        """Render ``request`` and write ``request.output`` atomically (EXR passes or sRGB PNG/TIFF)."""
        from .renderer import render_layers, write_passes

        write_passes(request.output, render_layers(self, request), self, request)

    def render_layers(self, request: RenderRequest) -> dict[str, np.ndarray]:
        """Render ``request`` without writing it: linear passes by name (``projections.imageio.PASSES``).

        ``rgb``, ``coverage`` (the terrain matte: 0 for sky), ``depth`` and
        ``normal``; the farm writes the ones a job chose (``render.passes``).
        """
        from .renderer import render_layers

        return render_layers(self, request)

    def __call__(self, request: RenderRequest) -> None:
        self.render(request)
