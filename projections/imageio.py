"""The one place that reads and writes image files (OpenImageIO).

Float data is written as float (or half) EXR channels; integer formats get the
sRGB transfer when asked to (``encode_srgb``), so renderers can hand over
linear light. Writes go through :func:`projections.files.atomic_path`, so a
reader never sees a partial image and a failed write leaves the old file.

A job's frames are written by :func:`write_frame`: the passes the user chose
(``PASSES``: rgb, alpha, coverage, depth, normal) in the layout of the output
format (``OUTPUT_FORMATS``: 8-bit sRGB PNG, 16-bit sRGB TIFF, float EXR).
It is the one place that decides whether colour gets the sRGB transfer, and
:func:`pass_problems` says which choices a format cannot hold.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import OpenImageIO as oiio

from .errors import ImageIOError
from .files import atomic_path

__all__ = ["Image", "read_image", "write_image", "IMAGE_EXTENSIONS", "FLOAT_EXTENSIONS", "is_image_path",
           "image_spec", "image_format", "linear_to_srgb", "srgb_to_linear",
           "PASSES", "DEFAULT_PASSES", "OutputFormat", "OUTPUT_FORMATS", "output_format", "pass_problems",
           "frame_channels", "layers_of", "write_frame"]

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


def _default_channels(n: int) -> tuple[str, ...]:
    return {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}.get(
        n, tuple(f"C{i}" for i in range(n))
    )



def _undecodable_is_corrupt(fn):
    """OpenImageIO hands a corrupt file's header text and error messages to Python as str, which
    raises UnicodeDecodeError on garbage bytes: that is a corrupt image, said as such."""
    import functools

    @functools.wraps(fn)
    def wrapper(path, *args, **kwargs):
        try:
            return fn(path, *args, **kwargs)
        except UnicodeDecodeError:
            raise ImageIOError(str(path), "cannot decode image (its header holds undecodable text: corrupt)") from None

    return wrapper


@_undecodable_is_corrupt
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


@_undecodable_is_corrupt
def image_format(path: str | os.PathLike) -> str:
    """The stored pixel type of an image file ('half', 'float', 'uint8', 'uint16', ...) without reading pixels."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ImageIOError(str(path), f"cannot open image ({oiio.geterror() or 'unreadable'})")
    try:
        return str(inp.spec().format)
    finally:
        inp.close()


@_undecodable_is_corrupt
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
    try:
        with atomic_path(path) as tmp:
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
    except OSError as exc:
        raise ImageIOError(path, f"cannot write: {exc.strerror or exc}") from None


# ---------------------------------------------------------------- a job's frames: passes and formats
# The table lives in a light module (no OpenImageIO) so that validating a spec does not load this one.
from .image_formats import (  # noqa: E402
    _MATTES, DEFAULT_PASSES, OUTPUT_FORMATS, PASSES, OutputFormat, frame_channels, output_format,
    pass_problems,
)


def layers_of(image: Image) -> dict[str, np.ndarray]:
    """A rendered view's passes by name, from its channel names (R G B or Y, A, coverage, Z, N.X N.Y N.Z).

    A renderer's ``A`` is its terrain coverage (a rendered view has no frame of its own to mask),
    so it becomes the ``coverage`` layer; a ``coverage`` channel wins over it.
    """
    names = image.channels
    px = image.pixels
    out: dict[str, np.ndarray] = {}
    if all(c in names for c in ("R", "G", "B")):
        out["rgb"] = px[..., [names.index(c) for c in ("R", "G", "B")]]
    elif "Y" in names:
        out["rgb"] = np.repeat(px[..., names.index("Y"), None], 3, axis=2)
    for channel, layer in (("A", "coverage"), ("coverage", "coverage"), ("Z", "depth")):
        if channel in names:
            out[layer] = px[..., names.index(channel)]
    if all(c in names for c in PASSES["normal"]):
        out["normal"] = px[..., [names.index(c) for c in PASSES["normal"]]]
    return out


def write_frame(path: str | os.PathLike, layers: Mapping[str, np.ndarray], passes: Sequence[str] = DEFAULT_PASSES,
                metadata: Mapping[str, object] | None = None, *, linear: bool = True, premultiplied: bool = False,
                half: bool = False) -> None:
    """Write a frame's chosen passes in the layout of the format its extension names.

    ``layers`` maps pass names to (H, W) or (H, W, k) float arrays; a missing
    ``alpha`` is opaque, and alpha and coverage are clamped to [0, 1]. PNG and TIFF get R G B (+ A: the alpha or the
    coverage pass), 8 and 16 bits, with the sRGB transfer applied to linear
    colour (``linear``; integer sources are display colour already) — the one
    place that decides it — and straight alpha: colour ``premultiplied`` by the
    alpha pass (a dome's rim) is divided back. EXR gets float (``half``) channels
    named as in ``PASSES``, colour left as given (premultiplied, as EXR expects).

    Example
    -------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> rgb = np.full((2, 3, 3), 0.5, np.float32)
    >>> write_frame(os.path.join(d, "f.png"), {"rgb": rgb})
    >>> read_image(os.path.join(d, "f.png")).channels
    ('R', 'G', 'B', 'A')
    """
    path = os.fspath(path)
    fmt = output_format(path)
    problems = pass_problems(fmt, passes)
    if problems:
        raise ImageIOError(path, "; ".join(problems))
    arrays = {k: (np.asarray(v)[..., None] if np.asarray(v).ndim == 2 else np.asarray(v)) for k, v in layers.items()}
    shape = next((a.shape[:2] for a in arrays.values()), None)
    if shape is None:
        raise ImageIOError(path, "no pixels to write")
    for name, a in arrays.items():
        want = len(PASSES.get(name, ())) or a.shape[2]
        if a.ndim != 3 or a.shape[:2] != shape or a.shape[2] != want:
            raise ImageIOError(path, f"pass {name} is {a.shape}, expected {shape + (want,)}")
    if "alpha" not in arrays:
        arrays["alpha"] = np.ones(shape + (1,), np.float32)
    for m in _MATTES:  # fractions of a pixel: resampling may leave them a rounding error outside [0, 1]
        if m in arrays:
            arrays[m] = np.clip(arrays[m], 0.0, 1.0)
    missing = [p for p in passes if p not in arrays]
    if missing:
        have = ", ".join(p for p in PASSES if p in arrays)
        raise ImageIOError(path, f"no {' or '.join(missing)} to write: the rendered views hold only {have}")
    if fmt.bits is None:
        stack = [arrays[p] for p in PASSES if p in passes]
        write_image(path, np.concatenate(stack, axis=-1).astype(np.float32, copy=False),
                    frame_channels(fmt, passes), metadata, half=half)
        return
    rgb = np.asarray(arrays["rgb"], np.float64)
    matte = next((p for p in _MATTES if p in passes), None)
    if premultiplied and matte == "alpha":
        a = arrays["alpha"].astype(np.float64)
        rgb = np.where(a > 0.0, rgb / np.where(a > 0.0, a, 1.0), 0.0)  # straight alpha, as PNG and TIFF hold it
    stack = [rgb] + ([arrays[matte].astype(np.float64)] if matte else [])
    write_image(path, np.concatenate(stack, axis=-1), frame_channels(fmt, passes), metadata,
                bits=fmt.bits, encode_srgb=linear)
