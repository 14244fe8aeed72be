"""The slit route to an ODS image for pinhole-only renderers (Terragen): narrow tiles rotated around the head.

An ODS pixel's ray starts on the eyes' circle at its own azimuth, which no
single pinhole camera can do; but a narrow strip of azimuths shares almost the
same eye position. Each eye gets ``strips`` strips around the head (strip k
centred at azimuth λ_k = 2π(k + ½)/strips − π, the equirect's own column grid),
and each strip is split in elevation: one central band up to ``c`` = min(falloff
start, 60°) above and below the horizon, and ``bands`` bands in each polar cap
(the falloff's range, where the eye moves in toward the head). A tile is a
pinhole camera at its eye position for the strip's azimuth and the band's
middle elevation (the ODS origin of docs/conventions.md), looking along that
direction's ray (turned toward the zero-parallax point), with a symmetric
frustum just wide enough for its share of the image (plus a pixel) at the
image's angular resolution.

:func:`assemble_slits` joins them: each output pixel samples (bilinearly) the
tile of its azimuth and elevation, in the direction from that tile's eye toward
where the pixel's own ray points (for a zero-parallax distance f: the point at
f along the head-centre ray), so points at f are exact and the error elsewhere
is the eye's offset from its true position, about (IPD/2)·(π/strips)·|1/D − 1/f|
radians for a point at distance D (docs/projections.md has the measured table).

Example
-------
>>> from projections.rays import RayImage
>>> tiles = slit_tiles(RayImage("equirect", 64, 64, eye="top_bottom", ipd=1.0), 16, 2)
>>> len(tiles), tiles[0].name
(160, 'L.s000.b0')
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .camera import Camera, basis_to_angles
from .errors import ProjectionError
from .rays import RayImage, falloff_scale

__all__ = ["Tile", "slit_tiles", "slit_views", "assemble_slits", "slit_rays", "slit_error", "sphere", "ground",
           "CENTRAL_BAND"]

#: The central band reaches at most this elevation (degrees): a pinhole tile stays well under 180 degrees tall.
CENTRAL_BAND = 60.0


@dataclass(frozen=True)
class Tile:
    """One pinhole tile in rig-local coordinates: its eye (-1 left, +1 right), strip and band, origin,
    basis (right, up, forward) and frustum (fov degrees, width, height)."""

    name: str
    sign: float
    strip: int
    band: int
    origin: tuple[float, float, float]
    right: tuple[float, float, float]
    up: tuple[float, float, float]
    forward: tuple[float, float, float]
    fov: float
    width: int
    height: int


def _band_edges(rays: RayImage, bands: int) -> np.ndarray:
    """Elevation edges (radians, ascending) of the bands: polar caps of ``bands`` each and the central band."""
    c = CENTRAL_BAND if rays.falloff is None else min(max(rays.falloff, 0.0), CENTRAL_BAND)
    cap = np.linspace(c, 90.0, bands + 1)
    return np.radians(np.concatenate([-cap[::-1], cap if c > 0.0 else cap[1:]]))


def _direction(lam, phi) -> np.ndarray:
    lam, phi = np.broadcast_arrays(np.asarray(lam, np.float64), np.asarray(phi, np.float64))
    return np.stack([np.cos(phi) * np.sin(lam), np.sin(phi), np.cos(phi) * np.cos(lam)], axis=-1)


def _origin(rays: RayImage, sign: float, lam: float, phi: float) -> np.ndarray:
    s = float(falloff_scale(np.array(phi), rays.falloff, rays.lens == "equirect"))
    k = sign * s * rays.ipd / 2.0
    return np.array([k * math.cos(lam), 0.0, -k * math.sin(lam)])


def _toward(d: np.ndarray, origin: np.ndarray, rays: RayImage) -> np.ndarray:
    """The sampling direction from ``origin`` for lens directions ``d``: toward f·d (or d itself)."""
    if rays.zero_parallax is None:
        return d
    u = d - origin / rays.zero_parallax
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    return u / np.where(n > 0.0, n, 1.0)  # (a pixel outside the image has d = 0 and stays 0)


def _resolution(rays: RayImage) -> float:
    """Radians per pixel of one eye's image at its finest."""
    h, w = rays.eye_shape
    return 2.0 * math.pi / w if rays.lens == "equirect" else math.radians(rays.aperture) / w


def _sees(rays: RayImage, d: np.ndarray) -> bool:
    """Whether the image looks in any of the directions ``d`` (a fisheye sees a cone about its axis)."""
    if rays.lens == "equirect":
        return True
    t = math.radians(rays.tilt)
    axis = np.array([0.0, math.cos(t), math.sin(t)])
    margin = 2.0 * _resolution(rays) + math.pi / 64
    return bool((np.arccos(np.clip(d @ axis, -1.0, 1.0)) <= math.radians(rays.aperture) / 2.0 + margin).any())


@functools.lru_cache(maxsize=16)
def slit_tiles(rays: RayImage, strips: int, bands: int) -> tuple[Tile, ...]:
    """The tiles of both eyes of an ODS ``rays`` image (an equirect pair, or one fisheye eye), in rig-local terms."""
    if rays.lens not in ("equirect", "fisheye") or rays.eye == "mono":
        raise ProjectionError(f"the slit route makes ODS equirect or fisheye images, not a {rays.eye} {rays.lens}")
    signs = (-1.0, 1.0) if rays.eye in ("top_bottom", "side_by_side") else ((-1.0,) if rays.eye == "L" else (1.0,))
    edges = _band_edges(rays, bands)
    pitch = _resolution(rays)
    half = math.pi / strips
    grid = np.linspace(0.0, 1.0, 17)
    tiles = []
    for sign in signs:
        eye = "L" if sign < 0 else "R"
        for k in range(strips):
            lam = 2.0 * math.pi * (k + 0.5) / strips - math.pi
            for b in range(len(edges) - 1):
                lo, hi = edges[b], edges[b + 1]
                mid = 0.5 * (lo + hi)
                gl, gp = np.meshgrid(lam - half + 2 * half * grid, lo + (hi - lo) * grid)
                d = _direction(gl, gp).reshape(-1, 3)
                if not _sees(rays, d):
                    continue
                o = _origin(rays, sign, lam, mid)
                f = _toward(_direction(lam, mid), o, rays)
                r = np.array([math.cos(lam), 0.0, -math.sin(lam)])
                r = r - (r @ f) * f
                r /= np.linalg.norm(r)
                u = np.cross(f, r)  # rig-local frames are x right, y up, z forward: up = forward × right
                s = _toward(d, o, rays)
                z = s @ f
                if z.min() <= 0.05:
                    raise ProjectionError(f"slit tile {eye} strip {k} band {b} would be too wide for a pinhole; "
                                          "use more strips or bands")
                tx = np.abs(s @ r / z).max()
                ty = np.abs(s @ u / z).max()
                p = math.tan(pitch)
                w = 2 * int(math.ceil(tx / p)) + 4  # two pixels of margin each side for the bilinear samples
                h = 2 * int(math.ceil(ty / p)) + 4
                fov = math.degrees(2.0 * math.atan(w * p / 2.0))
                tiles.append(Tile(f"{eye}.s{k:03d}.b{b}", sign, k, b, tuple(o), tuple(r), tuple(u), tuple(f), fov, w, h))
    return tuple(tiles)


def tile_camera(camera: Camera, tile: Tile) -> Camera:
    """The world pinhole camera of ``tile`` for a rig whose frame is ``camera``."""
    R = camera.rotation()
    right, up, forward = (R @ np.asarray(v) for v in (tile.right, tile.up, tile.forward))
    h, p, b = basis_to_angles(right, up, forward)
    pos = tuple(float(v) for v in np.asarray(camera.position, np.float64) + R @ np.asarray(tile.origin))
    return Camera(position=pos, heading=h, pitch=p, bank=b, fov=tile.fov, width=tile.width, height=tile.height)


def slit_views(camera: Camera, rays: RayImage, strips: int, bands: int):
    """The rig's views: one pinhole camera per tile (named ``L.s012.b3``)."""
    from .rigs import View

    return tuple(View(t.name, tile_camera(camera, t)) for t in slit_tiles(rays, strips, bands))


def slit_rays(rays: RayImage, strips: int, bands: int, block: slice = slice(None)):
    """What the slit route makes of the pixel centres of the image rows ``block``: (inside, tile index, origin,
    direction) in rig-local terms (the tile's eye and the sampling direction), for the assembly and for
    measuring the route against the direct rays."""
    tiles = slit_tiles(rays, strips, bands)
    wid = rays.width
    rows, cols = np.meshgrid(np.arange(rays.height)[block] + 0.5, np.arange(wid) + 0.5, indexing="ij")
    hgt = rows.shape[0]
    eh, ew = rays.eye_shape
    sign = np.full((hgt, wid), -1.0 if rays.eye == "L" else 1.0)
    if rays.eye == "top_bottom":
        sign = np.where(rows >= eh, 1.0, -1.0)
        rows = np.where(rows >= eh, rows - eh, rows)
    elif rays.eye == "side_by_side":
        sign = np.where(cols >= ew, 1.0, -1.0)
        cols = np.where(cols >= ew, cols - ew, cols)
    inside, d = rays.lens_directions(rows, cols, eh, ew)
    lam = np.arctan2(d[..., 0], d[..., 2])
    phi = np.arcsin(np.clip(d[..., 1], -1.0, 1.0))
    k = np.clip(np.floor((lam + math.pi) / (2 * math.pi) * strips).astype(np.int64), 0, strips - 1)
    edges = _band_edges(rays, bands)
    b = np.clip(np.searchsorted(edges, phi, side="right") - 1, 0, len(edges) - 2)
    nb = len(edges) - 1
    key_of = np.full(2 * strips * nb, -1, np.int64)  # (eye, strip, band) → tile index
    for i, t in enumerate(tiles):
        key_of[((t.sign > 0) * strips + t.strip) * nb + t.band] = i
    index = np.where(inside, key_of[((sign > 0) * strips + k) * nb + b], -1)
    missing = inside & (index < 0)
    if missing.any():
        raise ProjectionError(f"{int(missing.sum())} pixels have no slit tile (a planning fault)")
    origins = np.array([t.origin for t in tiles] + [(0.0, 0.0, 0.0)])
    origin = origins[index]  # index -1: the zero row
    direction = np.where(inside[..., None], _toward(d, origin, rays), 0.0)
    return inside, index, origin, direction


def _bilinear(img: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Bilinear samples of (h, w, c) ``img`` at continuous coordinates (pixel centres at i + 0.5), edges clamped."""
    h, w = img.shape[:2]
    y = np.clip(rows - 0.5, 0.0, h - 1.0)
    x = np.clip(cols - 0.5, 0.0, w - 1.0)
    y0 = np.minimum(np.floor(y).astype(np.int64), max(h - 2, 0))
    x0 = np.minimum(np.floor(x).astype(np.int64), max(w - 2, 0))
    y1 = np.minimum(y0 + 1, h - 1)
    x1 = np.minimum(x0 + 1, w - 1)
    fy = (y - y0)[:, None]
    fx = (x - x0)[:, None]
    return ((img[y0, x0] * (1 - fx) + img[y0, x1] * fx) * (1 - fy)
            + (img[y1, x0] * (1 - fx) + img[y1, x1] * fx) * fy)


def assemble_slits(rays: RayImage, strips: int, bands: int, tiles: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The ODS image from its rendered tiles (name → (h, w, c) float pixels): ((H, W, c) pixels, (H, W) inside).

    Pixels outside the image (a fisheye's corners) are 0, and ``inside`` is 0 there.
    """
    plan = slit_tiles(rays, strips, bands)
    missing = [t.name for t in plan if t.name not in tiles]
    if missing:
        raise ProjectionError(f"{len(missing)} slit tiles are missing (the first: {missing[0]})")
    first = np.asarray(tiles[plan[0].name])
    channels = first.shape[2] if first.ndim == 3 else 1
    out = np.zeros((rays.height, rays.width, channels), np.float32)
    seen = np.zeros((rays.height, rays.width), np.float32)
    images = {}
    for start in range(0, rays.height, _BLOCK):
        block = slice(start, min(start + _BLOCK, rays.height))
        inside, index, _, direction = slit_rays(rays, strips, bands, block)
        seen[block] = inside
        flat = index.ravel()
        order = np.argsort(flat, kind="stable")
        starts = np.searchsorted(flat[order], np.arange(len(plan) + 1))
        dirs = direction.reshape(-1, 3)
        res = out[block].reshape(-1, channels)
        for i in np.flatnonzero(np.diff(starts)):
            t = plan[i]
            sel = order[starts[i]:starts[i + 1]]
            img = images.get(t.name)
            if img is None:
                img = images[t.name] = _tile_pixels(tiles[t.name], t, channels)
            s = dirs[sel]
            z = s @ np.asarray(t.forward)
            tan = math.tan(math.radians(t.fov) / 2.0)
            a = (s @ np.asarray(t.right)) / (z * tan)
            b = (s @ np.asarray(t.up)) / (z * tan) * t.width / t.height
            res[sel] = _bilinear(img, (1.0 - b) * t.height / 2.0, (a + 1.0) * t.width / 2.0)
        out[block] = res.reshape(out[block].shape)
    return out, seen


#: Image rows the assembly and the error measure handle at once (memory: about 200 bytes a pixel).
_BLOCK = 256


def _tile_pixels(pixels, t: Tile, channels: int) -> np.ndarray:
    img = np.asarray(pixels, np.float32)
    img = img[..., None] if img.ndim == 2 else img
    if img.shape[:2] != (t.height, t.width) or img.shape[2] != channels:
        raise ProjectionError(f"slit tile {t.name} is {img.shape[1]}x{img.shape[0]} with {img.shape[2]} channels, "
                              f"expected {t.width}x{t.height} with {channels}")
    return img


def sphere(radius: float):
    """An analytic scene for :func:`slit_error`: a sphere of ``radius`` metres about the head (every direction at
    a known distance). Returns the hit distance along rig-local rays (inf for none)."""
    def hit(o, d):
        b = np.einsum("...i,...i", o, d)
        c = np.einsum("...i,...i", o, o) - radius * radius
        return -b + np.sqrt(np.maximum(b * b - c, 0.0))
    return hit


def ground(height: float, beyond: float | None = None):
    """An analytic scene for :func:`slit_error`: level ground ``height`` metres below the head, and (``beyond``) a
    sphere of that radius for the rays that miss it."""
    far = sphere(beyond) if beyond else None

    def hit(o, d):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d[..., 1] < 0.0, (-height - o[..., 1]) / d[..., 1], np.inf)
        if far is not None:
            t = np.where(np.isfinite(t), t, far(o, d))
        return t
    return hit


def slit_error(rays: RayImage, strips: int, bands: int, scene) -> np.ndarray:
    """Per pixel, how far the point the slit route shows lies from the point the direct per-pixel rays show, in
    an analytic ``scene`` (:func:`sphere`, :func:`ground`): the angle, seen from the pixel's own eye, between its
    direct ray and the slit pixel's point, in units of the image's pixel (2π/width for a panorama,
    aperture/size for a dome: the pixel at the equator, or at the dome's centre). NaN outside the image or where
    the scene has nothing (sky)."""
    out = np.empty((rays.height, rays.width))
    cols = np.arange(rays.width) + 0.5
    for start in range(0, rays.height, _BLOCK):
        block = slice(start, min(start + _BLOCK, rays.height))
        rows = np.arange(rays.height)[block] + 0.5
        inside, o_d, d_d = rays.rays(rows[:, None], cols[None, :])
        _, _, o_s, d_s = slit_rays(rays, strips, bands, block)
        t = scene(o_s, d_s)
        with np.errstate(invalid="ignore"):
            v = o_s + t[..., None] * d_s - o_d
            n = np.linalg.norm(v, axis=-1)
            err = np.arctan2(np.linalg.norm(np.cross(v, d_d), axis=-1) / n, np.einsum("...i,...i", v, d_d) / n)
        out[block] = np.where(inside & np.isfinite(t) & np.isfinite(scene(o_d, d_d)), err / _resolution(rays), np.nan)
    return out
