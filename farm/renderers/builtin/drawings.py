"""What a terrain carries drawn on it for a render: line segments, a paint layer, point labels.

:func:`drawings_for` gathers them from the settings once per terrain (the
overlays' files read and reprojected with the terrain's georeference, the mesh
wireframe, the filled-void tint) and :class:`Drawings` is what the kernel packs
into ``P`` (segments) and the ground texture (paint). Tests and callers can
build a :class:`Drawings` by hand and pass it to ``render_heightfield``.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from terrain.errors import TerrainError
from terrain.geo.features import PointLabel, SegmentSet, point_labels, polygon_mask, segments, srgb_to_linear
from terrain.geo.vectors import off_terrain
from terrain.heightfield import Heightfield

from ..errors import RenderError
from .settings import BuiltinRenderer

__all__ = ["Drawings", "drawings_for", "FILLED_RGBA"]

#: the tint of filled voids: linear magenta at half opacity
FILLED_RGBA = (0.6, 0.05, 0.6, 0.5)

#: no more than this many wireframe edges (each a segment record in ``P``)
MAX_EDGES = 3_000_000


@dataclass(frozen=True, eq=False)
class Drawings:
    """``segments`` to drape; ``paint`` (ny, nx, 4) float32 premultiplied linear RGBA on the terrain's grid
    (row 0 south) or None; ``labels`` for points."""

    segments: SegmentSet = field(default_factory=SegmentSet.empty)
    paint: np.ndarray | None = None
    labels: tuple[PointLabel, ...] = ()

    @property
    def empty(self) -> bool:
        return len(self.segments) == 0 and self.paint is None and not self.labels


NONE = Drawings()

_CACHE: "weakref.WeakKeyDictionary[Heightfield, tuple[str, Drawings]]" = weakref.WeakKeyDictionary()


def _key(settings: BuiltinRenderer) -> str:
    return repr((settings.overlays, settings.style.mesh, settings.show_filled))


def drawings_for(hf: Heightfield, settings: BuiltinRenderer) -> Drawings:
    """The drawings ``settings`` asks for on ``hf``, remembered per terrain (the last settings)."""
    if not settings.overlays and settings.style.mesh is None and not settings.show_filled:
        return NONE
    key = _key(settings)
    got = _CACHE.get(hf)
    if got is not None and got[0] == key:
        return got[1]
    sets, labels = [], []
    paint = None
    if settings.style.mesh is not None and settings.style.mesh.draw == "wireframe":
        sets.append(wireframe(hf, settings.style.mesh))
    georef = hf.metadata.get("georef")
    for overlay in settings.overlays:
        try:
            features = overlay.read(georef if georef is not None else _own_frame(overlay))
            off = off_terrain(features, hf.extent, georef) if georef is not None else None
            if off:  # a wrong CRS or swapped lon/lat: drawing nothing is not what was asked
                raise RenderError(f"cannot draw the overlay: {off}", path=overlay.path)
            sets.append(segments(features, overlay.style))
            labels += point_labels(features, overlay.style)
            fill = (polygon_mask(features, overlay.style, hf.shape, float(hf.spacing), hf.origin, supersample=2)
                    if features.polygons and overlay.style.fill else None)
        except TerrainError as exc:  # the file's own problem (foreign, no CRS, bad geometry): not worth a retry
            raise RenderError(f"cannot draw the overlay: {exc}", path=overlay.path) from exc
        if fill is not None:
            paint = fill if paint is None else fill + paint * (1.0 - fill[..., 3:4])
    filled = hf.metadata.get("filled")
    if settings.show_filled and filled is not None and np.any(filled):
        f = np.asarray(filled, np.float32)[..., None]
        tint = np.concatenate([np.asarray(FILLED_RGBA[:3], np.float32) * FILLED_RGBA[3], [FILLED_RGBA[3]]]).astype(np.float32)
        voids = f * tint  # premultiplied; under the polygon fills
        paint = voids if paint is None else paint + voids * (1.0 - paint[..., 3:4])
    out = Drawings(SegmentSet.concat(sets), None if paint is None else np.ascontiguousarray(paint, np.float32),
                   tuple(labels))
    _CACHE[hf] = (key, out)
    return out


def _own_frame(overlay) -> SimpleNamespace:
    """A terrain without a georeference: take the file's coordinates as local metres (its own CRS, no offset)."""
    import pyogrio

    from terrain.geo.vectors import FEATURE_FORMATS

    try:
        crs = pyogrio.read_info(overlay.path, layer=overlay.layer if overlay.layer is not None else 0).get("crs")
    except Exception:  # noqa: BLE001 - read() opens the file again and names its problem properly
        crs = None
    implied = FEATURE_FORMATS.get(_ext(overlay.path), (None, None, None))[2]
    return SimpleNamespace(crs=crs or implied or "EPSG:3857", offset=(0.0, 0.0))


def _ext(path: str) -> str:
    import os

    return os.path.splitext(path)[1].lower()


def wireframe(hf: Heightfield, mesh) -> SegmentSet:
    """The unique edges of ``hf``'s mesh at ``mesh.level`` (terrain.mesh.lod_meshes) as pixel-wide segments."""
    m = _lod(hf, mesh.level)
    f = m.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    if len(e) > MAX_EDGES:
        raise RenderError(f"style.mesh: level {mesh.level} of a {hf.shape[1]}×{hf.shape[0]} terrain has {len(e)} "
                          f"edges; expected at most {MAX_EDGES} (choose a coarser level)")
    v = m.vertices
    rgba = np.append(srgb_to_linear(mesh.colour), mesh.opacity).astype(np.float32)
    n = len(e)
    return SegmentSet(v[e[:, 0], :2].copy(), v[e[:, 1], :2].copy(), np.tile(rgba, (n, 1)),
                      np.full(n, mesh.width, np.float32), np.ones(n, bool))


def _lod(hf: Heightfield, level: int):
    from terrain.errors import TerrainError
    from terrain.mesh import lod_meshes

    try:
        return lod_meshes(hf, level + 1)[level]
    except TerrainError as exc:
        raise RenderError(f"style.mesh.level: {exc}") from None
