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

__all__ = ["read_ter", "write_ter", "read_ter_info", "read_ter_header", "probe_ter", "TerHeader", "ter_quantisation"]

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


#: Bounds on what a header may claim before anything is believed (Terragen's own limits are far inside).
MAX_SCALE_M = 1e6          # metres per terrain unit in SCAL
MAX_HEADER_BYTES = 1 << 20  # chunks before ALTW; a real header has a few dozen bytes


class _Chunks:
    """Reads a header from a file a little at a time, so a long header is read in full and a short file is
    reported as truncated at the right byte."""

    def __init__(self, path: str, fh, size: int):
        self.path, self.fh, self.size = path, fh, size
        self.buf = b""
        self.pos = 0

    def take(self, n: int, what: str) -> bytes:
        if self.pos + n > self.size:
            raise TerrainFormatError(self.path, f"truncated: {what} at byte {self.pos} needs {n} bytes, "
                                                f"file has {self.size - self.pos} left")
        if self.pos + n > MAX_HEADER_BYTES:
            raise TerrainFormatError(self.path, f"no ALTW elevation data within the first {MAX_HEADER_BYTES:,} bytes "
                                                "(not a terrain header)")
        while len(self.buf) < self.pos + n:
            more = self.fh.read(max(4096, len(self.buf)))
            if not more:
                raise TerrainFormatError(self.path, f"truncated: {what} at byte {self.pos} (the file shrank while read)")
            self.buf += more
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out


def _parse_header(path: str, fh, size: int) -> TerHeader:
    r = _Chunks(path, fh, size)
    start = r.take(min(16, size), "the file signature")
    if len(start) < 16 or start[:8] != b"TERRAGEN":
        raise TerrainFormatError(path, "not a Terragen file (it does not start with 'TERRAGEN')")
    if start[8:16] != b"TERRAIN ":
        raise TerrainFormatError(path, f"a Terragen file but not a terrain ({start[8:16]!r} instead of 'TERRAIN ')")
    h = TerHeader()
    while True:
        marker = r.take(4, "a chunk marker")
        if marker == b"SIZE":
            h.size = struct.unpack("<h", r.take(4, "the SIZE chunk")[:2])[0]
        elif marker in (b"XPTS", b"YPTS"):
            if h.size is None:
                raise TerrainFormatError(path, f"{marker.decode()} chunk before SIZE (the spec wants SIZE first)")
            value = struct.unpack("<H", r.take(4, f"the {marker.decode()} chunk")[:2])[0]
            if marker == b"XPTS":
                h.xpts = value
            else:
                h.ypts = value
        elif marker == b"SCAL":
            h.scale = struct.unpack("<3f", r.take(12, "the SCAL chunk"))
        elif marker == b"CRAD":
            h.radius_km = struct.unpack("<f", r.take(4, "the CRAD chunk"))[0]
        elif marker == b"CRVM":
            h.curve_mode = struct.unpack("<I", r.take(4, "the CRVM chunk"))[0]
        elif marker == b"ALTW":
            if h.size is None:
                raise TerrainFormatError(path, "ALTW elevation data before the SIZE chunk")
            h.height_scale, h.base_height = struct.unpack("<hh", r.take(4, "the ALTW HeightScale/BaseHeight"))
            h.data_offset = r.pos
            break
        elif marker == b"EOF ":
            raise TerrainFormatError(path, "EOF marker before any ALTW elevation data")
        else:
            raise TerrainFormatError(path, f"unknown chunk {marker!r} at byte {r.pos - 4} (.ter chunks have no length, so it cannot be skipped)")
    if h.xpts is None:
        h.xpts = h.size + 1
    if h.ypts is None:
        h.ypts = h.size + 1
    if h.size < 1 or h.xpts < 2 or h.ypts < 2:
        raise TerrainFormatError(path, f"bad grid size (SIZE {h.size}, XPTS {h.xpts}, YPTS {h.ypts})")
    if min(h.xpts, h.ypts) != h.size + 1:
        raise TerrainFormatError(path, f"SIZE {h.size} disagrees with XPTS {h.xpts} × YPTS {h.ypts} (SIZE is the shortest side − 1)")
    for axis, v in zip("xyz", h.scale):
        if not (math.isfinite(v) and 0 < v <= MAX_SCALE_M):
            raise TerrainFormatError(path, f"SCAL {axis} = {v:g} m per terrain unit is outside the expected range "
                                           f"(0, {MAX_SCALE_M:g}]")
    return h


def read_ter_header(path: str | os.PathLike) -> TerHeader:
    """The header of a .ter file, checked against the file's size: every reader (data, info, validation) starts here.

    Reads only the chunks and the 4 bytes of the EOF marker, so a header that
    claims more heights than the file holds is refused before anything is allocated.
    """
    path = os.fspath(path)
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise TerrainFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise TerrainFormatError(path, "is a directory, not a heightfield file") from None
    except OSError as exc:
        raise TerrainFormatError(path, f"cannot read: {exc.strerror or exc}") from None
    with fh:
        size = os.fstat(fh.fileno()).st_size
        h = _parse_header(path, fh, size)
        n = h.xpts * h.ypts
        end = h.data_offset + 2 * n
        pad = 2 if n % 2 else 0
        if end > size:
            raise TerrainFormatError(
                path, f"truncated: ALTW claims {n:,} heights ({h.xpts}×{h.ypts}, {2 * n:,} bytes from byte "
                      f"{h.data_offset}) but the file holds only {(size - h.data_offset) // 2:,}")
        fh.seek(end)
        tail = fh.read(pad + 4)
    found = tail[pad:pad + 4]
    if found != b"EOF ":
        hint = ""
        if pad and tail[:4] == b"EOF ":
            hint = " (the 2 pad bytes after an odd number of heights are missing)"
        elif found == b"" and end + pad >= size:
            hint = " (the file ends there)"
        raise TerrainFormatError(path, f"no 'EOF ' marker after the elevation data{' and its 2 pad bytes' if pad else ''} "
                                       f"at byte {end + pad} (found {found!r}){hint}")
    return h


def _spacing(path: str, h: TerHeader) -> float:
    sx, sy, _ = h.scale
    if not math.isclose(sx, sy, rel_tol=1e-6):
        raise TerrainFormatError(path, f"SCAL x {sx:g} ≠ y {sy:g}: non-square cells are not supported")
    return float(sx)


def _values(path: str, h: TerHeader) -> np.ndarray:
    n = h.xpts * h.ypts
    try:
        values = np.fromfile(path, dtype="<i2", count=n, offset=h.data_offset)
    except OSError as exc:
        raise TerrainFormatError(path, f"cannot read: {exc.strerror or exc}") from None
    if values.size != n:
        raise TerrainFormatError(path, f"truncated: ALTW needs {n:,} heights but only {values.size:,} are there")
    return values.reshape(h.ypts, h.xpts)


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
    h = read_ter_header(path)
    spacing = _spacing(path, h)
    values = _values(path, h)
    metres = (h.base_height + values.astype(np.float64) * (h.height_scale / 65536.0)) * float(h.scale[2])
    meta = {
        "format": "ter",
        "ter_scale": tuple(float(s) for s in h.scale),
        "ter_radius_km": float(h.radius_km),
        "ter_curve_mode": int(h.curve_mode),
        "ter_height_scale": int(h.height_scale),
        "ter_base_height": int(h.base_height),
    }
    return Heightfield(metres.astype(np.float32), spacing=spacing, metadata=meta)


def probe_ter(path: str | os.PathLike) -> None:
    """Check a .ter file the way every reader will, without reading its heights (for ``farm validate``)."""
    path = os.fspath(path)
    _spacing(path, read_ter_header(path))


def read_ter_info(path: str | os.PathLike) -> HeightfieldInfo:
    """Size, spacing and height range of a .ter file (reads the header, then min/max of the int16 data)."""
    path = os.fspath(path)
    h = read_ter_header(path)
    spacing = _spacing(path, h)
    values = _values(path, h)
    lo, hi = int(values.min()), int(values.max())
    to_m = lambda v: (h.base_height + v * h.height_scale / 65536.0) * float(h.scale[2])  # noqa: E731
    rng = sorted((to_m(lo), to_m(hi)))
    extra = {
        "SCAL": "{:g} {:g} {:g} m/unit".format(*h.scale),
        "CRAD": f"{h.radius_km:g} km",
        "CRVM": f"{h.curve_mode} ({'draped' if h.curve_mode else 'flat'})",
        "ALTW": f"HeightScale {h.height_scale}, BaseHeight {h.base_height}",
        "precision": "int16: HeightScale/65536 · SCALz / 2 m",
    }
    return HeightfieldInfo(path, "ter", (h.ypts, h.xpts), spacing, (0.0, 0.0), (rng[0], rng[1]), extra)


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


def write_ter(path: str | os.PathLike, hf: Heightfield, *, curve_mode: int | None = None, radius_km: float | None = None,
              nodata_fill: float | None = None) -> None:
    """Write ``hf`` as .ter (atomically): SCAL = spacing in x, y and z.

    HeightScale and BaseHeight are chosen by :func:`ter_quantisation`; CRAD and
    CRVM come from the arguments, else from a .ter file's metadata, else the
    spec's defaults (6370 km, flat). .ter has no no-data: such points are written
    at ``nodata_fill`` metres, else at the lowest height (``terrain.formats.convert``
    refuses that unless asked, see :func:`terrain.formats.losses`).
    """
    path = os.fspath(path)
    ny, nx = hf.shape
    if nx > 65535 or ny > 65535 or min(nx, ny) - 1 > 32767:
        raise TerrainFormatError(path, f"{nx}×{ny} is too large for .ter (at most 32768 points on the short side)")
    z = hf.heights.astype(np.float64)
    if hf.nodata is not None and hf.nodata.any():
        if nodata_fill is not None:
            if not math.isfinite(nodata_fill):
                raise TerrainFormatError(path, f"the no-data fill height must be a finite number, got {nodata_fill}")
            fill = float(nodata_fill)
        else:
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
