"""Where a studio session starts: a terrain file, a job spec (its terrain and camera), or a flat or fBm grid.

A spec whose terrain is a ``sketch`` source reopens that sketch: its base, its
camera and its strokes (replayed, so they can be undone), its noise. Any other
source is built (with its erosion steps) and becomes the base as it is. The spec's
``render``, ``view`` and ``cluster`` sections are kept (:class:`SpecSettings`), so a
spec the studio exports renders as the one it was opened from did.
"""
from __future__ import annotations

import copy
import dataclasses
import os
from dataclasses import dataclass

from .errors import StudioInputError
from .session import BaseTerrain, Session, key_json

__all__ = ["open_session", "SPEC_EXTENSIONS", "SpecSettings"]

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


@dataclass(frozen=True)
class SpecSettings:
    """The ``render``, ``view`` and ``cluster`` sections of the spec a session was opened from.

    ``sections`` holds them as the YAML gave them, except that their file paths (the fields a
    spec resolves against its folder: a colour map, an orthophoto, overlays, TLS files) are
    absolute; ``paths`` are where those lie, as key paths (``("render", "overlays", 0, "path")``).
    """

    sections: dict
    paths: tuple[tuple, ...] = ()

    @property
    def view_kind(self) -> str | None:
        view = self.sections.get("view")
        return next(iter(view)) if isinstance(view, dict) and len(view) == 1 else None

    def for_folder(self, folder: str) -> dict:
        """The sections for a spec written in ``folder``: paths relative to it when inside it, else absolute."""
        from .exports import relative_to

        out = copy.deepcopy(self.sections)
        for loc in self.paths:
            holder = out
            for key in loc[:-1]:
                holder = holder[key]
            value = holder[loc[-1]]
            holder[loc[-1]] = ([relative_to(v, folder) for v in value] if isinstance(value, (list, tuple))
                               else relative_to(value, folder))
        return out


def _path_fields(raw, parsed, loc: tuple):
    """(key path, resolved value) of every path field in ``raw``, walked beside the dataclasses parsed from it."""
    from jobs.schema import is_path_field, yaml_key

    if dataclasses.is_dataclass(parsed) and isinstance(raw, dict):
        for f in dataclasses.fields(parsed):
            key = yaml_key(f)
            if key not in raw or raw[key] is None:
                continue
            value = getattr(parsed, f.name)
            if is_path_field(f) and isinstance(value, (str, list, tuple)):
                yield loc + (key,), value
            else:
                yield from _path_fields(raw[key], value, loc + (key,))
    elif isinstance(raw, list) and isinstance(parsed, (list, tuple)) and len(raw) == len(parsed):
        for i, (r, p) in enumerate(zip(raw, parsed)):
            yield from _path_fields(r, p, loc + (i,))


def _spec_settings(path: str, spec) -> SpecSettings:
    from jobs.yamlsource import decode_spec_bytes, load_located

    with open(path, "rb") as fh:  # the spec loaded already: it reads as the loader read it
        doc = load_located(decode_spec_bytes(fh.read(), path), path).data
    sections = {k: copy.deepcopy(doc[k]) for k in ("render", "view", "cluster") if isinstance(doc.get(k), dict)}
    parsed = {"render": getattr(spec.render, "renderer", None), "cluster": getattr(spec, "cluster", None)}
    found = []
    for name in ("render", "cluster"):
        if name in sections:
            found += _path_fields(sections[name], parsed[name], (name,))
    view = sections.get("view")
    if isinstance(view, dict) and len(view) == 1:
        kind = next(iter(view))
        found += _path_fields(view[kind], spec.view.rig, ("view", kind))
    for loc, value in found:  # absolute, as the loaded spec resolved them
        holder = sections
        for key in loc[:-1]:
            holder = holder[key]
        holder[loc[-1]] = list(value) if isinstance(value, tuple) else value
    return SpecSettings(sections, tuple(loc for loc, _ in found))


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
    s.spec_settings = _spec_settings(path, spec)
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
