"""Heightfields as images: float EXR, 16-bit PNG and TIFF (through ``projections.imageio``).

Images store the north edge first, so rows are flipped on the way in and out
(docs/conventions.md); a round trip returns the same array.

- **EXR**: one float32 channel ``Y`` in metres, exact; no-data is NaN; spacing
  and origin in the header attributes ``tgsfarm:spacing``, ``tgsfarm:origin_x``,
  ``tgsfarm:origin_y`` (floats, which EXR keeps to float32 only: 74.6 reads back as
  74.5999984741211) and exactly in ``tgsfarm:geometry``, JSON text
  ``{"spacing": s, "origin": [x, y]}`` (read first; files without it read the floats).
  A geo-referenced terrain (``metadata["georef"]``, see terrain.geo) keeps it as
  ``tgsfarm:georef`` (JSON text), and its filled voids (``metadata["filled"]``) as a
  second channel ``filled`` (1 where filled).
- **PNG / TIFF**: one 16-bit channel; the height range, spacing and origin are a
  JSON object in the ImageDescription (PNG ``Description`` text chunk, TIFF tag
  270). Value v stands for ``lo + v/65535·(hi − lo)``, so heights come back within
  (hi − lo)/131070 m. With a no-data mask, v = 0 is no-data and 1..65535 span the
  range. A float TIFF (32 bits per sample) is read as metres.
- A sidecar ``<file>.json`` with the same keys (``height_min``, ``height_max``,
  ``spacing``, ``origin``) describes an image some other tool wrote; without
  either, integer images are read over 0..1000 m (``height_range_assumed``).
"""
from __future__ import annotations

import json
import os

import numpy as np

from projections.errors import ProjectionError
from projections.imageio import read_image, write_image

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._checks import require_finite
from .quant16 import DEFAULT_IMAGE_RANGE, dequantise16, quantise16

__all__ = ["read_exr", "write_exr", "read_png16", "write_png16", "read_sidecar", "probe_image", "DEFAULT_IMAGE_RANGE"]

_KEY = "tgsfarm"


def _read(path: str, what: str):
    if not os.path.exists(path):
        raise TerrainFormatError(path, "no such file")
    try:
        return read_image(path)
    except ProjectionError as exc:
        raise TerrainFormatError(path, f"not a readable {what} image ({getattr(exc, 'message', exc)})") from None
    except UnicodeDecodeError:  # a header attribute that is not text (projections.imageio decodes them all)
        raise TerrainFormatError(path, f"not a readable {what} image (a header attribute is not valid text)") from None


def _write(path: str, *args, **kwargs) -> None:
    try:
        write_image(path, *args, **kwargs)
    except ProjectionError as exc:
        raise TerrainFormatError(path, getattr(exc, "message", str(exc))) from None


def probe_image(path: str | os.PathLike) -> None:
    """Check an image heightfield's header and sidecar without reading its pixels (for ``farm validate``)."""
    from projections.imageio import image_spec

    path = os.fspath(path)
    try:
        width, height, _ = image_spec(path)
    except ProjectionError as exc:
        raise TerrainFormatError(path, f"not a readable image ({getattr(exc, 'message', exc)})") from None
    except UnicodeDecodeError:  # OpenImageIO's message about a corrupt header is not always valid text
        raise TerrainFormatError(path, "not a readable image (corrupt header)") from None
    if width < 2 or height < 2:
        raise TerrainFormatError(path, f"{width}×{height} pixels: a heightfield needs at least 2 × 2")
    _geometry(read_sidecar(path), path)


def read_sidecar(path: str) -> dict:
    """The JSON sidecar ``<path>.json`` as a dict, or {} if there is none."""
    side = path + ".json"
    if not os.path.exists(side):
        return {}
    try:
        with open(side, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise TerrainFormatError(side, f"sidecar is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise TerrainFormatError(side, "sidecar must hold a JSON object")
    return data


def _first_channel(path: str, pixels: np.ndarray) -> np.ndarray:
    if pixels.ndim != 3 or pixels.shape[2] < 1:
        raise TerrainFormatError(path, f"unexpected pixel layout {pixels.shape}")
    return pixels[..., 0]


def _geometry(meta: dict, path: str) -> tuple[float, tuple[float, float]]:
    try:
        spacing = float(meta.get("spacing", 30.0))
        origin = tuple(float(v) for v in meta.get("origin", (0.0, 0.0)))
    except (TypeError, ValueError):
        raise TerrainFormatError(path, f"bad spacing/origin in metadata: {meta!r}") from None
    if not spacing > 0 or len(origin) != 2:
        raise TerrainFormatError(path, f"bad spacing/origin in metadata: {meta!r}")
    return spacing, origin  # type: ignore[return-value]


def _exact_geometry(m: dict, path: str) -> dict | None:
    """Spacing and origin from the exact ``tgsfarm:geometry`` text, or None for a file written without it."""
    text = m.get(f"{_KEY}:geometry")
    if text is None:
        return None
    try:
        data = json.loads(str(text))
    except ValueError:
        raise TerrainFormatError(path, f"bad {_KEY}:geometry attribute: not JSON ({str(text)[:80]!r})") from None
    if not isinstance(data, dict) or "spacing" not in data or "origin" not in data:
        raise TerrainFormatError(path, f"bad {_KEY}:geometry attribute: expected "
                                       f'{{"spacing": s, "origin": [x, y]}}, got {str(text)[:80]!r}')
    return {"spacing": data["spacing"], "origin": data["origin"]}


def read_exr(path: str | os.PathLike) -> Heightfield:
    """Read a float EXR heightfield: channel Y, else Z, height, R, else the first.

    Example
    -------
    >>> hf = read_exr("dem.exr")  # doctest: +SKIP
    """
    path = os.fspath(path)
    img = _read(path, "EXR")
    names = [c.lower() for c in img.channels]
    pick = next((names.index(n) for n in ("y", "z", "height", "r") if n in names), 0)
    z = _first_channel(path, img.pixels[..., pick:pick + 1])[::-1].astype(np.float32)
    m = img.metadata
    meta = _exact_geometry(m, path) or {"spacing": m.get(f"{_KEY}:spacing", 30.0),
                                        "origin": (m.get(f"{_KEY}:origin_x", 0.0), m.get(f"{_KEY}:origin_y", 0.0))}
    meta.update(read_sidecar(path))
    sp, origin = _geometry(meta, path)
    nan = np.isnan(z)
    out: dict = {"format": "exr"}
    if f"{_KEY}:georef" in m:
        from ..geo.georef import GeoRef
        from ..errors import TerrainParameterError

        try:
            out["georef"] = GeoRef.from_json(str(m[f"{_KEY}:georef"]))
        except TerrainParameterError as exc:
            raise TerrainFormatError(path, f"bad {_KEY}:georef attribute ({exc})") from None
    if "filled" in img.channels:
        out["filled"] = np.ascontiguousarray(img.channel("filled")[::-1] > 0.5)
    return Heightfield(z, sp, origin, nan if nan.any() else None, out)


def write_exr(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write ``hf`` as a float32 EXR (exact); no-data becomes NaN."""
    path = os.fspath(path)
    require_finite(path, hf)
    z = hf.heights.astype(np.float32)
    if hf.nodata is not None:
        z = np.where(hf.nodata, np.float32(np.nan), z)
    spacing, ox, oy = float(hf.spacing), float(hf.origin[0]), float(hf.origin[1])
    meta = {f"{_KEY}:spacing": spacing, f"{_KEY}:origin_x": ox, f"{_KEY}:origin_y": oy,  # float32 in the file
            f"{_KEY}:geometry": json.dumps({"spacing": spacing, "origin": [ox, oy]})}  # exact (repr digits)
    georef = hf.metadata.get("georef")
    if georef is not None:
        meta[f"{_KEY}:georef"] = json.dumps(georef.to_json())
    filled = hf.metadata.get("filled")
    if filled is not None and np.shape(filled) == hf.shape:
        pixels = np.stack([z, np.asarray(filled, np.float32)], axis=-1)[::-1]
        _write(path, np.ascontiguousarray(pixels), channels=("Y", "filled"), metadata=meta)
        return
    _write(path, np.ascontiguousarray(z[::-1]), channels=("Y",), metadata=meta)


def read_png16(
    path: str | os.PathLike,
    *,
    height_range: tuple[float, float] | None = None,
) -> Heightfield:
    """Read a 16-bit (or 8-bit) greyscale PNG/TIFF heightfield; a float TIFF is read as metres.

    The height range comes from ``height_range``, else the file's description,
    else a sidecar, else :data:`DEFAULT_IMAGE_RANGE`.
    """
    path = os.fspath(path)
    if path.lower().endswith((".tif", ".tiff")) and _is_geotiff(path):
        from .geotiff import read_geotiff  # a DEM: its CRS says where it lies and in what units

        return read_geotiff(path)
    img = _read(path, "PNG/TIFF")
    raw = _first_channel(path, img.pixels)[::-1]
    meta: dict = {}
    desc = img.metadata.get("ImageDescription", "")
    if isinstance(desc, str) and desc.startswith("{"):
        try:
            parsed = json.loads(desc)
            if isinstance(parsed, dict) and parsed.get(_KEY):
                meta.update(parsed)
        except ValueError:
            pass
    meta.update(read_sidecar(path))
    sp, origin = _geometry(meta, path)
    out_meta: dict = {"format": os.path.splitext(path)[1].lower().lstrip(".")}
    if img.metadata.get("oiio:BitsPerSample") == 32:  # float TIFF: metres as stored
        z = raw.astype(np.float32)
        nan = np.isnan(z)
        return Heightfield(z, sp, origin, nan if nan.any() else None, out_meta)
    z, nodata, notes = dequantise16(np.rint(raw.astype(np.float64) * 65535.0), meta, height_range, path)
    return Heightfield(z, sp, origin, nodata, {**out_meta, **notes})


def _is_geotiff(path: str) -> bool:
    """Whether a TIFF carries a CRS or a geotransform (GeoTIFF tags), which this module's TIFFs never do."""
    try:
        import warnings

        import rasterio
        from rasterio.errors import NotGeoreferencedWarning, RasterioError
    except ImportError:
        return False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as ds:
                return ds.crs is not None or not ds.transform.is_identity
    except RasterioError:
        return False


def write_tiff(path: str | os.PathLike, hf: Heightfield) -> None:
    """A ``.tif``: a float32 GeoTIFF with the CRS and place when ``hf`` has a georef (a DEM terrain: nothing
    lost), else a plain 16-bit greyscale TIFF as :func:`write_png16` writes it."""
    if hf.metadata.get("georef") is not None:
        from .geotiff import write_geotiff

        write_geotiff(path, hf)
        return
    write_png16(path, hf)


def write_png16(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write ``hf`` as a 16-bit greyscale PNG or TIFF (by extension) with its range in the description."""
    path = os.fspath(path)
    v, meta = quantise16(hf, path)
    meta = {_KEY: 1, **meta}
    _write(path, np.ascontiguousarray(v[::-1]), channels=("Y",), metadata={"ImageDescription": json.dumps(meta)}, bits=16)
