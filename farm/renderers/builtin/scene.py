"""Loading heightfields for rendering and caching what a worker has already prepared."""
from __future__ import annotations

import functools
import os
import weakref
from dataclasses import dataclass

import numpy as np

from terrain.heightfield import Heightfield

from ..errors import RenderError
from .accel import Accel, build_accel
from .materials import sky_visibility

__all__ = ["Prepared", "prepare", "load_terrain", "cached_terrain"]


@dataclass(frozen=True, eq=False)
class Prepared:
    """A heightfield ready to render: its acceleration structure, per-grid-point normals and sky visibility."""

    hf: Heightfield
    accel: Accel
    normals: np.ndarray  # (ny, nx, 3) float32, unit
    sky_vis: np.ndarray  # (ny, nx) float32: share of the sky each grid point sees


_PREPARED: "weakref.WeakKeyDictionary[Heightfield, Prepared]" = weakref.WeakKeyDictionary()


def prepare(hf: Heightfield) -> Prepared:
    """The render-ready form of ``hf``, built once per Heightfield object."""
    got = _PREPARED.get(hf)
    if got is None:
        h = hf.heights
        if hf.nodata is not None and hf.nodata.any():
            # Holes render as the lowest ground rather than as spikes of garbage.
            h = np.where(hf.nodata, np.min(h[~hf.nodata]) if (~hf.nodata).any() else 0.0, h).astype(np.float32)
        if not np.all(np.isfinite(h)):
            raise RenderError("heights contain NaN or infinity (mark holes with nodata instead)")
        gy, gx = np.gradient(h.astype(np.float64), hf.spacing)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        got = Prepared(hf, build_accel(h), n.astype(np.float32), sky_visibility(h, float(hf.spacing)))
        _PREPARED[hf] = got
    return got


def load_terrain(path: str) -> Heightfield:
    """Read a heightfield file: whatever ``terrain.read_heightfield`` reads, else a one-channel EXR.

    The EXR fallback follows docs/conventions.md (north row first on disk) and takes
    the grid spacing from the ``spacing`` attribute (30 m without one).
    """
    try:
        from terrain import read_heightfield  # type: ignore[attr-defined]
    except ImportError:
        read_heightfield = None
    if read_heightfield is not None:
        try:
            return read_heightfield(path)
        except Exception as exc:  # the terrain package's own errors say what is wrong
            raise RenderError(f"cannot read terrain: {exc}", path=path) from exc
    from projections.imageio import read_image

    try:
        img = read_image(path)
    except Exception as exc:
        raise RenderError(f"cannot read terrain: {exc}", path=path) from exc
    meta = img.metadata
    spacing = float(meta.get("spacing", 30.0))
    origin = (float(meta.get("origin_x", 0.0)), float(meta.get("origin_y", 0.0)))
    return Heightfield(np.ascontiguousarray(img.pixels[::-1, :, 0]), spacing, origin)


@functools.lru_cache(maxsize=2)
def _cached(path: str, mtime_ns: int, size: int) -> Prepared:
    return prepare(load_terrain(path))


def cached_terrain(path: str) -> Prepared:
    """``prepare(load_terrain(path))``, remembered per worker process while the file is unchanged."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise RenderError(f"cannot read terrain: {exc.strerror}", path=path) from exc
    return _cached(os.path.abspath(path), st.st_mtime_ns, st.st_size)


# -------------------------------------------------------------------------------- styled geometry

EARTH_RADIUS = 6_371_000.0  # metres (mean radius)

_STYLED: "weakref.WeakKeyDictionary[Prepared, tuple[tuple, Prepared]]" = weakref.WeakKeyDictionary()
_CURVED: "weakref.WeakKeyDictionary[Prepared, tuple[tuple, Prepared]]" = weakref.WeakKeyDictionary()


def styled_terrain(prep: Prepared, terrace: float | None, flat_level: int | None) -> Prepared:
    """``prep`` with the style's heightfield transforms applied (terraces every ``terrace`` metres, or the
    LOD mesh's flat triangles at ``flat_level``), remembered per terrain; ``prep`` itself when neither."""
    if terrace is None and flat_level is None:
        return prep
    key = (terrace, flat_level)
    got = _STYLED.get(prep)
    if got is not None and got[0] == key:
        return got[1]
    hf = prep.hf
    h = prep.accel.heights.astype(np.float64)  # holes already filled by prepare()
    normals = None
    if flat_level is not None:
        h, normals = _flat_triangles(hf, h, flat_level)
    if terrace is not None:
        h = terraced(h, terrace)
    new = Heightfield(h.astype(np.float32), hf.spacing, hf.origin, None, dict(hf.metadata))
    if normals is None:
        out = prepare(new)
    else:
        out = Prepared(new, build_accel(new.heights), normals, sky_visibility(new.heights, float(hf.spacing)))
    _STYLED[prep] = (key, out)
    return out


def terraced(heights: np.ndarray, step: float) -> np.ndarray:
    """Vertical contouring: every height down to the multiple of ``step`` below it (flat terraces at k·step).

    Example
    -------
    >>> terraced(np.array([0.0, 9.9, 10.0, 25.0, -0.5]), 10.0).tolist()
    [0.0, 0.0, 10.0, 20.0, -10.0]
    """
    return np.floor(np.asarray(heights, np.float64) / step) * step


def _flat_triangles(hf: Heightfield, h: np.ndarray, level: int) -> tuple[np.ndarray, np.ndarray]:
    """Heights of the LOD mesh's triangles at every grid point (linear in each triangle), and the normal of
    the triangle each grid point lies in (so shading is flat per triangle)."""
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    from terrain.errors import TerrainError
    from terrain.mesh import lod_meshes

    try:
        mesh = lod_meshes(Heightfield(h.astype(np.float32), hf.spacing, hf.origin), level + 1)[level]
    except TerrainError as exc:
        raise RenderError(f"style.mesh.level: {exc}") from None
    v = mesh.vertices
    tri = Triangulation(v[:, 0], v[:, 1], mesh.faces)
    xs, ys = hf.coordinates()
    X, Y = np.meshgrid(xs, ys)
    z = np.asarray(LinearTriInterpolator(tri, v[:, 2])(X, Y).filled(np.nan))
    z = np.where(np.isfinite(z), z, h)
    which = tri.get_trifinder()(X, Y)
    fn = mesh.face_normals()
    fn = np.where(fn[:, 2:3] < 0, -fn, fn)  # upward
    n = np.where((which >= 0)[..., None], fn[np.maximum(which, 0)], np.array([0.0, 0.0, 1.0]))
    return z, n.astype(np.float32)


def curved_terrain(prep: Prepared, x: float, y: float) -> Prepared:
    """``prep`` lowered by d²/2R, d the distance from (x, y) (the camera's ground point), R the Earth's radius.

    Rebuilt per camera position (the views of one frame share it, so it is built once per frame) and
    remembered for the last position: this is exact for straight rays, where bending the rays instead
    would need a curved traversal of the acceleration structure. Sky visibility is the flat terrain's
    (curvature changes it by ~d/R, under 0.2% at 10 km).
    """
    key = (float(x), float(y))
    got = _CURVED.get(prep)
    if got is not None and got[0] == key:
        return got[1]
    hf = prep.hf
    xs, ys = hf.coordinates()
    drop = ((xs[None, :] - x) ** 2 + (ys[:, None] - y) ** 2) / (2.0 * EARTH_RADIUS)
    h = (prep.accel.heights.astype(np.float64) - drop).astype(np.float32)
    new = Heightfield(h, hf.spacing, hf.origin, None, dict(hf.metadata))
    gy, gx = np.gradient(h.astype(np.float64), hf.spacing)
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    out = Prepared(new, build_accel(h), n.astype(np.float32), prep.sky_vis)
    _CURVED[prep] = (key, out)
    return out
