"""Terragen .ter terrain files, to the letter of Planetside's specification.

Layout (little-endian, every chunk 4-byte aligned, no chunk carries a length):
``"TERRAGEN" "TERRAIN "``, then chunks ``SIZE`` (int16 shortest side − 1, 2 pad
bytes), ``XPTS``/``YPTS`` (uint16 + 2 pad; needed if not square), ``SCAL``
(3 × float32 metres per terrain unit), ``CRAD`` (float32 planet radius, km),
``CRVM`` (uint32 curve mode), ``ALTW`` (int16 HeightScale, int16 BaseHeight,
xpts·ypts int16 values row by row from the southern edge, 2 pad bytes after an
odd count), and ``"EOF "``. A value v is ``BaseHeight + v·HeightScale/65536``
terrain units, × SCAL z for metres.

Quantisation: the writer picks the smallest integer HeightScale (and the
BaseHeight nearest the middle of the range) that fits the heights in int16, so a
round trip is exact to HeightScale/65536 · SCALz / 2 metres (about 0.014 m for
1 km of relief at 30 m units). .ter has no no-data: such points are written at
the lowest height.

Example
-------
>>> import numpy as np, tempfile, os
>>> from terrain.heightfield import Heightfield
>>> p = os.path.join(tempfile.mkdtemp(), "t.ter")
>>> write_ter(p, Heightfield(np.array([[0, 10], [20, 30]], np.float32)))
>>> np.round(read_ter(p).heights, 2).tolist()  # within 0.0007 m: HeightScale 3, SCAL 30
[[0.0, 10.0], [20.0, 30.0]]
"""
from __future__ import annotations

import math
import os
import struct

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._atomic import atomic_write_bytes
from ._info import HeightfieldInfo

__all__ = ["read_ter", "write_ter", "read_ter_info", "TerHeader", "ter_quantisation"]

MAGIC = b"TERRAGENTERRAIN "
DEFAULT_SCALE = 30.0
DEFAULT_RADIUS_KM = 6370.0


class TerHeader:
    """The chunks before the elevation data, and where the data starts."""

    __slots__ = ("xpts", "ypts", "size", "scale", "radius_km", "curve_mode", "height_scale", "base_height", "data_offset")

    def __init__(self):
        self.xpts = self.ypts = self.size = None
        self.scale = (DEFAULT_SCALE, DEFAULT_SCALE, DEFAULT_SCALE)
        self.radius_km = DEFAULT_RADIUS_KM
        self.curve_mode = 0
        self.height_scale = self.base_height = self.data_offset = None


def _parse_header(path: str, buf: bytes) -> TerHeader:
    if len(buf) < 16 or buf[:8] != b"TERRAGEN":
        raise TerrainFormatError(path, "not a Terragen file (it does not start with 'TERRAGEN')")
    if buf[8:16] != b"TERRAIN ":
        raise TerrainFormatError(path, f"a Terragen file but not a terrain ({buf[8:16]!r} instead of 'TERRAIN ')")
    h = TerHeader()
    pos = 16

    def need(n: int, what: str) -> None:
        if pos + n > len(buf):
            raise TerrainFormatError(path, f"truncated: {what} at byte {pos} needs {n} bytes, file has {len(buf) - pos} left")

    while True:
        need(4, "a chunk marker")
        marker = buf[pos : pos + 4]
        pos += 4
        if marker == b"SIZE":
            need(4, "the SIZE chunk")
            h.size = struct.unpack_from("<h", buf, pos)[0]
            pos += 4
        elif marker in (b"XPTS", b"YPTS"):
            if h.size is None:
                raise TerrainFormatError(path, f"{marker.decode()} chunk before SIZE (the spec wants SIZE first)")
            need(4, f"the {marker.decode()} chunk")
            value = struct.unpack_from("<H", buf, pos)[0]
            pos += 4
            if marker == b"XPTS":
                h.xpts = value
            else:
                h.ypts = value
        elif marker == b"SCAL":
            need(12, "the SCAL chunk")
            h.scale = struct.unpack_from("<3f", buf, pos)
            pos += 12
        elif marker == b"CRAD":
            need(4, "the CRAD chunk")
            h.radius_km = struct.unpack_from("<f", buf, pos)[0]
            pos += 4
        elif marker == b"CRVM":
            need(4, "the CRVM chunk")
            h.curve_mode = struct.unpack_from("<I", buf, pos)[0]
            pos += 4
        elif marker == b"ALTW":
            if h.size is None:
                raise TerrainFormatError(path, "ALTW elevation data before the SIZE chunk")
            need(4, "the ALTW HeightScale/BaseHeight")
            h.height_scale, h.base_height = struct.unpack_from("<hh", buf, pos)
            h.data_offset = pos + 4
            break
        elif marker == b"EOF ":
            raise TerrainFormatError(path, "EOF marker before any ALTW elevation data")
        else:
            raise TerrainFormatError(path, f"unknown chunk {marker!r} at byte {pos - 4} (.ter chunks have no length, so it cannot be skipped)")
    if h.xpts is None:
        h.xpts = h.size + 1
    if h.ypts is None:
        h.ypts = h.size + 1
    if h.size < 1 or h.xpts < 2 or h.ypts < 2:
        raise TerrainFormatError(path, f"bad grid size (SIZE {h.size}, XPTS {h.xpts}, YPTS {h.ypts})")
    if min(h.xpts, h.ypts) != h.size + 1:
        raise TerrainFormatError(path, f"SIZE {h.size} disagrees with XPTS {h.xpts} × YPTS {h.ypts} (SIZE is the shortest side − 1)")
    return h


def _read_bytes(path: str) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise TerrainFormatError(path, "no such file") from None
    except OSError as exc:
        raise TerrainFormatError(path, f"cannot read: {exc.strerror or exc}") from None


def _spacing(path: str, h: TerHeader) -> float:
    sx, sy, _ = h.scale
    if not (sx > 0 and sy > 0):
        raise TerrainFormatError(path, f"SCAL x, y must be positive, got {sx:g}, {sy:g}")
    if not math.isclose(sx, sy, rel_tol=1e-6):
        raise TerrainFormatError(path, f"SCAL x {sx:g} ≠ y {sy:g}: non-square cells are not supported")
    return float(sx)


def read_ter(path: str | os.PathLike) -> Heightfield:
    """Read a .ter file as metres, row 0 the southern edge.

    ``metadata`` keeps the file's SCAL, CRAD, CRVM, HeightScale and BaseHeight
    (``ter_scale``, ``ter_radius_km``, ``ter_curve_mode``, ``ter_height_scale``,
    ``ter_base_height``).

    Example
    -------
    >>> read_ter("/work/shared/samples/ter/sunset.ter").shape  # doctest: +SKIP
    (257, 257)
    """
    path = os.fspath(path)
    buf = _read_bytes(path)
    h = _parse_header(path, buf)
    n = h.xpts * h.ypts
    end = h.data_offset + 2 * n
    pad = 2 if n % 2 else 0
    if end > len(buf):
        raise TerrainFormatError(
            path, f"truncated: ALTW needs {n} heights ({h.xpts}×{h.ypts}) but only {(len(buf) - h.data_offset) // 2} are there"
        )
    if buf[end + pad : end + pad + 4] != b"EOF ":
        found = buf[end + pad : end + pad + 4]
        raise TerrainFormatError(path, f"no 'EOF ' marker after the elevation data at byte {end + pad} (found {found!r})")
    values = np.frombuffer(buf, dtype="<i2", count=n, offset=h.data_offset).reshape(h.ypts, h.xpts)
    metres = (h.base_height + values.astype(np.float64) * (h.height_scale / 65536.0)) * float(h.scale[2])
    meta = {
        "format": "ter",
        "ter_scale": tuple(float(s) for s in h.scale),
        "ter_radius_km": float(h.radius_km),
        "ter_curve_mode": int(h.curve_mode),
        "ter_height_scale": int(h.height_scale),
        "ter_base_height": int(h.base_height),
    }
    return Heightfield(metres.astype(np.float32), spacing=_spacing(path, h), metadata=meta)


def read_ter_info(path: str | os.PathLike) -> HeightfieldInfo:
    """Size, spacing and height range of a .ter file (reads the header, then min/max of the int16 data)."""
    path = os.fspath(path)
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise TerrainFormatError(path, "no such file") from None
    with fh:
        head = fh.read(256)
        h = _parse_header(path, head)
        n = h.xpts * h.ypts
        fh.seek(h.data_offset)
        values = np.fromfile(fh, dtype="<i2", count=n)
    if values.size != n:
        raise TerrainFormatError(path, f"truncated: ALTW needs {n} heights but only {values.size} are there")
    lo, hi = int(values.min()), int(values.max())
    to_m = lambda v: (h.base_height + v * h.height_scale / 65536.0) * float(h.scale[2])
    rng = sorted((to_m(lo), to_m(hi)))
    extra = {
        "SCAL": "{:g} {:g} {:g} m/unit".format(*h.scale),
        "CRAD": f"{h.radius_km:g} km",
        "CRVM": f"{h.curve_mode} ({'draped' if h.curve_mode else 'flat'})",
        "ALTW": f"HeightScale {h.height_scale}, BaseHeight {h.base_height}",
    }
    return HeightfieldInfo(path, "ter", (h.ypts, h.xpts), _spacing(path, h), (0.0, 0.0), (rng[0], rng[1]), extra)


def ter_quantisation(lo_units: float, hi_units: float) -> tuple[int, int]:
    """(HeightScale, BaseHeight) that fit heights lo..hi (terrain units) into int16 with the finest step.

    Example
    -------
    >>> ter_quantisation(-29.9, 32.2)
    (63, 1)
    """
    base = int(round((lo_units + hi_units) / 2.0))
    # v = (z − base)·65536/HeightScale must land in [−32768, 32767]
    need = max((base - lo_units) * 65536.0 / 32768.0, (hi_units - base) * 65536.0 / 32767.0, 1e-9)
    scale = max(1, math.ceil(need - 1e-9))
    while True:
        if (base - lo_units) * 65536.0 / scale <= 32768.0 + 1e-6 and (hi_units - base) * 65536.0 / scale <= 32767.0 + 1e-6:
            break
        scale += 1
    return scale, base


def write_ter(path: str | os.PathLike, hf: Heightfield, *, curve_mode: int | None = None, radius_km: float | None = None) -> None:
    """Write ``hf`` as .ter (atomically): SCAL = spacing in x, y and z.

    HeightScale and BaseHeight are chosen by :func:`ter_quantisation`; CRAD and
    CRVM come from the arguments, else from a .ter file's metadata, else the
    spec's defaults (6370 km, flat). No-data points are written at the lowest height.
    """
    path = os.fspath(path)
    ny, nx = hf.shape
    if nx > 65535 or ny > 65535 or min(nx, ny) - 1 > 32767:
        raise TerrainFormatError(path, f"{nx}×{ny} is too large for .ter (at most 32768 points on the short side)")
    z = hf.heights.astype(np.float64)
    if hf.nodata is not None and hf.nodata.any():
        fill = np.min(z[~hf.nodata]) if (~hf.nodata).any() else 0.0
        z = np.where(hf.nodata, fill, z)
    if not np.all(np.isfinite(z)):
        raise TerrainFormatError(path, "heights contain NaN or infinity (mark such points as no-data)")
    unit = float(hf.spacing)
    zu = z / unit
    lo, hi = float(zu.min()), float(zu.max())
    if lo < -32767 or hi > 32767 or hi - lo > 65535:
        raise TerrainFormatError(path, f"heights {lo * unit:g}..{hi * unit:g} m do not fit .ter's int16 range at {unit:g} m/unit")
    hs, base = ter_quantisation(lo, hi)
    v = np.clip(np.round((zu - base) * (65536.0 / hs)), -32768, 32767).astype("<i2")
    meta = hf.metadata or {}
    crvm = int(curve_mode if curve_mode is not None else meta.get("ter_curve_mode", 0))
    crad = float(radius_km if radius_km is not None else meta.get("ter_radius_km", DEFAULT_RADIUS_KM))
    parts = [
        MAGIC,
        b"SIZE", struct.pack("<hxx", min(nx, ny) - 1),
        b"XPTS", struct.pack("<Hxx", nx),
        b"YPTS", struct.pack("<Hxx", ny),
        b"SCAL", struct.pack("<3f", unit, unit, unit),
        b"CRAD", struct.pack("<f", crad),
        b"CRVM", struct.pack("<I", crvm),
        b"ALTW", struct.pack("<hh", hs, base), v.tobytes(),
        b"\x00\x00" if v.size % 2 else b"",
        b"EOF ",
    ]
    atomic_write_bytes(path, b"".join(parts))
