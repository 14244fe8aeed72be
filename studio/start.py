"""Where a studio session starts: a terrain file, a job spec (its terrain and camera), or a flat or fBm grid.

A spec whose terrain is a ``sketch`` source reopens that sketch: its base, its
camera and its strokes (replayed, so they can be undone), its noise. Any other
source is built (with its erosion steps) and becomes the base as it is.
"""
from __future__ import annotations

import os

from .errors import StudioInputError
from .session import BaseTerrain, Session, key_json

__all__ = ["open_session", "SPEC_EXTENSIONS"]

SPEC_EXTENSIONS = (".yaml", ".yml")


def open_session(source: str | None = None, *, fbm: int | None = None, size: int = 257, rows: int | None = None,
                 cell: float = 30.0, height: float = 200.0, altitude: float = 0.0,
                 view: tuple[int, int] = (960, 540)) -> Session:
    """A session over ``source`` (a terrain file or a job spec), else an fBm grid (``fbm`` seed) or a flat one."""
    if source is not None and fbm is not None:
        raise StudioInputError("--fbm", "give a terrain or spec file, or --fbm, not both")
    if source is None:
        if fbm is not None:
            s = Session.fbm(fbm, size=size, rows=rows, cell=cell, height=height, view=view)
        else:
            s = Session.flat(size=size, rows=rows, cell=cell, altitude=altitude, view=view)
        return s
    if not os.path.isfile(source):
        raise StudioInputError("SOURCE", f"no such file: {source}")
    name = os.path.splitext(os.path.basename(source))[0]
    if os.path.splitext(source)[1].lower() in SPEC_EXTENSIONS:
        s = _from_spec(source)
    else:
        s = Session.from_file(source, view=view)
    s.name = _plain(name)
    return s


def _plain(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_-]", "-", name).strip("-")[:60] or "studio"


def _from_spec(path: str) -> Session:
    import farm
    from jobs.spec import terrain_spacing
    from terrain.morph_sources import SketchSource

    spec = farm.load_spec(path)  # a SpecValidationError lists every problem
    src = spec.terrain.source
    if isinstance(src, SketchSource) and not spec.terrain.erode:
        base = _sketch_base(src)
        hf = src.base_terrain()
        cam = src.camera
        s = Session(hf, base, cam, noise=src.noise)
        for stroke in src.stroke_set().for_image(cam.width, cam.height):
            s.draw(stroke)
    else:
        hf = src.build(0.0 if spec.terrain.per_frame else None)
        for _, eroder in spec.terrain.erode:
            hf = eroder.apply(hf)
        if isinstance(src, SketchSource):
            cam = src.camera
        else:
            from .views import default_camera

            cam = default_camera(hf)
        s = Session(hf, BaseTerrain("built", path=None), cam)
    s.inputs = tuple(os.path.abspath(str(p)) for p in (path, getattr(src, "strokes", None), getattr(src, "base", None),
                                                              getattr(src, "path", None)) if isinstance(p, str))
    keys = _spec_keys(spec, terrain_spacing(src))
    s.set_plan([key_json(k) for k in keys], spec.camera.interpolation, spec.camera.constant_speed)
    return s


def _sketch_base(src) -> BaseTerrain:
    common = dict(size=src.size, rows=src.rows, cell=src.cell, height=src.height, altitude=src.altitude)
    if src.base is None:
        return BaseTerrain("flat", **common)
    if isinstance(src.base, int) and not isinstance(src.base, bool):
        return BaseTerrain("fbm", seed=src.base, **common)
    return BaseTerrain("file", path=os.path.abspath(str(src.base)), **common)


def _spec_keys(spec, spacing: float) -> list:
    import tgs
    from jobs.plan import _keyframe_positions  # geo keyframes ([lon, lat, alt]) in terrain metres, as the plan has them

    cam = spec.camera
    if cam.tgs:
        return tgs.load_camera_path(cam.tgs, spacing=spacing, tweens=cam.tweens)
    return [tgs.CameraKey(frame=k.frame, position=pos, heading=k.heading, pitch=k.pitch, bank=k.bank, fov=fov)
            for k, pos, fov in zip(cam.keyframes, _keyframe_positions(spec), cam.fovs())]
