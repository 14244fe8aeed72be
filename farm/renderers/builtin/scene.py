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
