"""The one place that reads and writes image files (OpenImageIO).

Float data is written as float (or half) EXR channels; integer formats get the
sRGB transfer when asked to (``encode_srgb``), so renderers can hand over
linear light. Writes are atomic: a temporary file in the same directory, then
``os.replace``, so a reader never sees a partial image.

Example
-------
>>> import numpy as np, tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "a.exr")
>>> write_image(path, np.ones((2, 3, 3), np.float32))
>>> read_image(path).pixels.shape
(2, 3, 3)
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import OpenImageIO as oiio

from .errors import ImageIOError

__all__ = ["Image", "read_image", "write_image", "IMAGE_EXTENSIONS", "FLOAT_EXTENSIONS", "is_image_path", "image_spec", "image_format", "linear_to_srgb", "srgb_to_linear"]

_INTEGER_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tga", ".ppm"}
#: Extensions of the image files the project reads and writes (through OpenImageIO).
IMAGE_EXTENSIONS = (".exr", ".tif", ".tiff", ".png", ".bmp", ".tga", ".jpg", ".jpeg", ".hdr", ".ppm")
#: Of those, the formats that hold floating-point (linear) data.
FLOAT_EXTENSIONS = (".exr", ".hdr")


def is_image_path(path: str | os.PathLike) -> bool:
    return os.fspath(path).lower().endswith(IMAGE_EXTENSIONS)


@dataclass(frozen=True, eq=False)
class Image:
    """Pixels (H, W, C), their channel names, and string/number metadata."""

    pixels: np.ndarray
    channels: tuple[str, ...]
    metadata: dict = field(default_factory=dict)

    def channel(self, name: str) -> np.ndarray:
        return self.pixels[..., self.channels.index(name)]


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once: toggling the umask while other threads create files would be a race.
_UMASK = _read_umask()


def _umask() -> int:
    return _UMASK


def _default_channels(n: int) -> tuple[str, ...]:
    return {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}.get(
        n, tuple(f"C{i}" for i in range(n))
    )


def image_spec(path: str | os.PathLike) -> tuple[int, int, tuple[str, ...]]:
    """(width, height, channel names) of an image file without reading its pixels."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ImageIOError(str(path), f"cannot open image ({oiio.geterror() or 'unreadable'})")
    try:
        spec = inp.spec()
        return spec.width, spec.height, tuple(spec.channelnames)
    finally:
        inp.close()


def image_format(path: str | os.PathLike) -> str:
    """The stored pixel type of an image file ('half', 'float', 'uint8', 'uint16', ...) without reading pixels."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ImageIOError(str(path), f"cannot open image ({oiio.geterror() or 'unreadable'})")
    try:
        return str(inp.spec().format)
    finally:
        inp.close()


def read_image(path: str | os.PathLike, dtype=np.float32) -> Image:
    """Read an image as (H, W, C) ``dtype`` (float: integer formats scaled to 0..1)."""
    path = str(path)
    if not os.path.exists(path):
        raise ImageIOError(path, "no such file")
    # Alpha stays as stored: no (un)premultiplication behind the caller's back.
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise ImageIOError(path, f"cannot open image ({oiio.geterror() or 'unknown format'})")
    try:
        spec = inp.spec()
        fmt = "float" if np.dtype(dtype).kind == "f" else oiio.UNKNOWN
        pixels = inp.read_image(0, 0, 0, spec.nchannels, fmt)
        if pixels is None or inp.has_error:
            raise ImageIOError(path, f"cannot decode image ({inp.geterror() or 'truncated or corrupt'})")
        pixels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
        meta = {a.name: a.value for a in spec.extra_attribs}
        return Image(pixels.astype(dtype, copy=False), tuple(spec.channelnames), meta)
    finally:
        inp.close()


def write_image(
    path: str | os.PathLike,
    pixels: np.ndarray,
    channels: Sequence[str] | None = None,
    metadata: Mapping[str, object] | None = None,
    *,
    bits: int | None = None,
    half: bool = False,
    encode_srgb: bool = False,
) -> None:
    """Write (H, W[, C]) pixels atomically; the format follows the extension.

    ``bits`` (8 or 16) picks the integer depth of PNG/TIFF (default 8 for PNG,
    16 for TIFF; TIFF/EXR given float data keep floats unless ``bits`` is set).
    ``half`` writes EXR as half floats. ``encode_srgb`` applies the sRGB
    transfer before quantising to integers (colour, not data).
    """
    path = str(path)
    arr = np.asarray(pixels)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3:
        raise ImageIOError(path, f"expected (H, W) or (H, W, C) pixels, got shape {arr.shape}")
    h, w, c = arr.shape
    channels = tuple(channels) if channels else _default_channels(c)
    if len(channels) != c:
        raise ImageIOError(path, f"{c} channels but {len(channels)} names")
    ext = Path(path).suffix.lower()
    if ext == ".exr":
        fmt = oiio.HALF if half else oiio.FLOAT
        data = np.asarray(arr, dtype=np.float32)  # no copy when it is float32 already
    elif ext in _INTEGER_EXTS or bits is not None or arr.dtype.kind in "ui" or ext not in (".tif", ".tiff"):
        nbits = bits or (8 if ext in _INTEGER_EXTS else 16)
        if arr.dtype.kind == "f":
            data = arr.astype(np.float64)
            if encode_srgb:
                colour = [i for i, n in enumerate(channels) if n.upper() in ("R", "G", "B", "Y")]
                data[..., colour] = linear_to_srgb(data[..., colour])
            data = np.clip(np.round(np.clip(data, 0.0, 1.0) * (2**nbits - 1)), 0, 2**nbits - 1)
        else:
            data = arr
        fmt = oiio.UINT8 if nbits == 8 else oiio.UINT16
        data = data.astype(np.uint8 if nbits == 8 else np.uint16)
    else:
        fmt = oiio.FLOAT
        data = np.asarray(arr, dtype=np.float32)  # no copy when it is float32 already
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.channelnames = channels
    if "A" in channels:
        spec.alpha_channel = channels.index("A")
        spec.attribute("oiio:UnassociatedAlpha", 1)
    for key, value in (metadata or {}).items():
        spec.attribute(str(key), value if isinstance(value, (int, float, str)) else str(value))
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp" + ext, dir=directory)
    os.close(fd)
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None:
            raise ImageIOError(path, f"no writer for '{ext}' ({oiio.geterror()})")
        if not out.open(tmp, spec):
            raise ImageIOError(path, f"cannot write: {out.geterror()}")
        ok = out.write_image(np.ascontiguousarray(data))
        err = out.geterror()
        out.close()
        if not ok:
            raise ImageIOError(path, f"cannot write: {err}")
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; frames are for everyone the umask allows
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
