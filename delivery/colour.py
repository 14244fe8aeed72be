"""Frames into display pictures: the one place linear light becomes the output transfer.

A job's frames are linear EXR (float, premultiplied) or display-referred 8/16-bit PNG/TIFF with the
sRGB transfer (what ``projections.imageio.write_frame`` writes, straight alpha). ``picture`` reads
the views one delivered frame needs, turns each into display RGB with ``to_display`` (sRGB or the
BT.709 OETF), composites alpha over black, packs stereo pairs and scales; the result is quantised
to the integer depth the encoder takes, so the encoder, the verifier and the sequence writer all
see the same code values.

RGB to Y'CbCr is done by FFmpeg's swscale through PyAV (``VideoFrame.reformat`` with the BT.709
matrix and the asked range): it is vectorised C with dithering and chroma filtering, faster than
numpy at 8K, and its matrix is checked against the BT.709 equations in tests/delivery/test_colour.py.

Example
-------
>>> import numpy as np
>>> float(to_display(np.array([0.18]), "bt709")[0])  # mid grey through the BT.709 OETF
0.4090077288641504
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from .errors import DeliveryInputError, DeliverySpecError

__all__ = ["TRANSFERS", "to_display", "display_rgb", "pack_stereo", "resize", "quantise", "picture",
           "TAGS", "colour_tags", "coded_frame", "frame_planes"]

#: Output transfers and their ITU-T H.273 transfer characteristic codes (what players read).
TRANSFERS = {"bt709": 1, "srgb": 13}
#: H.273 codes the movie is tagged with: primaries BT.709; matrix BT.709 (Y'CbCr) or 0 (RGB); range 1 limited, 2 full.
TAGS = {"primaries": 1, "matrix_yuv": 1, "matrix_rgb": 0, "range": {"limited": 1, "full": 2}}


def to_display(linear_rgb: np.ndarray, transfer: str) -> np.ndarray:
    """Linear light (scene values, 1.0 = diffuse white) → display code values 0..1 with ``transfer``.

    ``"srgb"``: IEC 61966-2-1; ``"bt709"``: the Rec. ITU-R BT.709 OETF
    (4.5·L below 0.018, else 1.099·L^0.45 − 0.099). Values are clipped to [0, 1] first; NaN becomes 0.
    """
    x = np.clip(np.nan_to_num(np.asarray(linear_rgb, dtype=np.float64), nan=0.0), 0.0, 1.0)
    if transfer == "srgb":
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    if transfer == "bt709":
        return np.where(x < 0.018, 4.5 * x, 1.099 * np.power(x, 0.45) - 0.099)
    raise DeliverySpecError("colour", f"unknown transfer {transfer!r} (known: {', '.join(TRANSFERS)})")


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4))


def display_rgb(pixels: np.ndarray, channels: Sequence[str], *, linear: bool, transfer: str) -> np.ndarray:
    """(H, W, 3) float64 display RGB of one image, alpha composited over black.

    ``linear``: float (EXR) pixels, premultiplied; otherwise sRGB-encoded code values 0..1 with
    straight alpha, passed through untouched when the output is sRGB and the image is opaque
    (so an 8-bit PNG delivered as an 8-bit sequence keeps its exact values).
    """
    names = [c.upper() for c in channels]
    if all(c in names for c in ("R", "G", "B")):
        rgb = pixels[..., [names.index(c) for c in ("R", "G", "B")]]
    elif "Y" in names:
        rgb = np.repeat(pixels[..., names.index("Y"), None], 3, axis=2)
    elif pixels.shape[-1] >= 3:
        rgb = pixels[..., :3]
    else:
        rgb = np.repeat(pixels[..., :1], 3, axis=2)
    alpha = pixels[..., names.index("A"), None] if "A" in names else None
    if linear:
        return to_display(rgb, transfer)  # premultiplied colour is already "over black"
    rgb = np.asarray(rgb, dtype=np.float64)
    opaque = alpha is None or bool(np.all(alpha >= 1.0))
    if opaque and transfer == "srgb":
        return np.clip(rgb, 0.0, 1.0)
    lin = _srgb_to_linear(np.clip(rgb, 0.0, 1.0))
    if not opaque:
        lin = lin * np.clip(alpha, 0.0, 1.0)
    return to_display(lin, transfer)


def pack_stereo(eyes: Sequence[np.ndarray], stereo: str | None) -> np.ndarray:
    """One picture from the views of a frame: the single view, or a stereo pair side by side / top and bottom."""
    if stereo is None:
        if len(eyes) != 1:
            raise DeliverySpecError("stereo", f"{len(eyes)} views but no stereo packing (side_by_side or top_bottom)")
        return eyes[0]
    if len(eyes) != 2:
        raise DeliverySpecError("views", f"stereo packing {stereo} needs 2 views (left, right), got {len(eyes)}")
    if eyes[0].shape != eyes[1].shape:
        raise DeliverySpecError("views", f"the eyes differ in size: {eyes[0].shape[1]}×{eyes[0].shape[0]} and "
                                         f"{eyes[1].shape[1]}×{eyes[1].shape[0]}")
    if stereo == "side_by_side":
        return np.concatenate(eyes, axis=1)
    if stereo == "top_bottom":
        return np.concatenate(eyes, axis=0)
    raise DeliverySpecError("stereo", f"unknown stereo packing {stereo!r} (known: side_by_side, top_bottom)")


def quantise(display: np.ndarray, bits: int) -> np.ndarray:
    """Display values 0..1 → uint8 (bits <= 8) or uint16 code values (rounded)."""
    if bits <= 8:
        return np.round(np.clip(display, 0.0, 1.0) * 255.0).astype(np.uint8)
    return np.round(np.clip(display, 0.0, 1.0) * 65535.0).astype(np.uint16)


def resize(codes: np.ndarray, width: int, height: int) -> np.ndarray:
    """Scale integer RGB code values (uint8 or uint16, (H, W, 3)) to ``width``×``height`` (Lanczos, swscale)."""
    if codes.shape[1] == width and codes.shape[0] == height:
        return codes
    import av

    fmt = "rgb24" if codes.dtype == np.uint8 else "rgb48le"
    frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(codes), format=fmt)
    return frame.reformat(width=width, height=height, interpolation="LANCZOS").to_ndarray()


def picture(sources: str | os.PathLike | Sequence[str | os.PathLike], *, transfer: str, bits: int,
            stereo: str | None = None, size: tuple[int, int] | None = None, native: bool = False) -> np.ndarray:
    """The delivered picture of one frame: read each view, to display RGB, pack, quantise to ``bits``, scale.

    ``sources``: a path, or one path per view (left, right for stereo). ``size``: (width, height) after packing.
    Returns (H, W, 3) uint8 (bits <= 8) or uint16. ``native``: an opaque 8-bit sRGB file stays uint8 even
    for ``bits`` 16 (the encoder's converter widens it itself; half the bytes through memory).
    """
    from projections.errors import ImageIOError
    from projections.imageio import read_image

    paths = [sources] if isinstance(sources, (str, os.PathLike)) else list(sources)
    eyes = []
    for p in paths:
        linear = os.fspath(p).lower().endswith((".exr", ".hdr"))
        try:
            codes = None if linear or transfer != "srgb" else _opaque_codes(p, bits, native)
            if codes is not None:
                eyes.append(codes)
                continue
            image = read_image(p)
        except ImageIOError as exc:
            raise DeliveryInputError(exc.path, exc.message) from None
        eyes.append(quantise(display_rgb(image.pixels, image.channels, linear=linear, transfer=transfer), bits))
    if len({e.dtype for e in eyes}) > 1:  # an 8-bit eye beside a 16-bit one: both 16
        eyes = [e.astype(np.uint16) * np.uint16(257) if e.dtype == np.uint8 else e for e in eyes]
    codes = pack_stereo(eyes, stereo)
    if size is not None:
        codes = resize(codes, *size)
    return codes


def _rgb_of(pixels: np.ndarray, channels: Sequence[str]) -> np.ndarray | None:
    names = [c.upper() for c in channels]
    if names[:3] == ["R", "G", "B"]:
        return pixels[..., :3]  # a view: no copy of an RGB file's pixels
    if all(c in names for c in ("R", "G", "B")):
        return pixels[..., [names.index(c) for c in ("R", "G", "B")]]
    if "Y" in names:
        return np.repeat(pixels[..., names.index("Y"), None], 3, axis=2)
    return None


def _opaque_codes(path, bits: int, native: bool = False) -> np.ndarray | None:
    """An opaque 8/16-bit sRGB file delivered as sRGB, in integers: its code values as they are (8 → 16 bits
    is × 257, exactly what the float route rounds to), without the float round trip of every pixel. None
    where the float route is needed (alpha below 1, 16 → 8 bits, other channel layouts)."""
    from projections.imageio import image_format, read_image

    stored = image_format(path)
    if stored not in ("uint8", "uint16") or (stored == "uint16" and bits <= 8):
        return None
    image = read_image(path, dtype=np.dtype(stored))
    rgb = _rgb_of(image.pixels, image.channels)
    if rgb is None:
        return None
    names = [c.upper() for c in image.channels]
    if "A" in names and not np.all(image.pixels[..., names.index("A")] == np.iinfo(stored).max):
        return None
    if stored == "uint8" and bits > 8 and not native:
        return rgb.astype(np.uint16) * np.uint16(257)
    return np.ascontiguousarray(rgb)


def colour_tags(transfer: str, colour_range: str, rgb: bool) -> dict[str, int]:
    """The H.273 codes for a stream: primaries, transfer, matrix, range."""
    return {"color_primaries": TAGS["primaries"], "color_trc": TRANSFERS[transfer],
            "colorspace": TAGS["matrix_rgb"] if rgb else TAGS["matrix_yuv"], "color_range": TAGS["range"][colour_range]}


def coded_frame(codes: np.ndarray, pix_fmt: str, colour_range: str, *, transfer: str | None = None,
                threads: int | None = None):
    """An ``av.VideoFrame`` in ``pix_fmt`` from RGB code values: a plane shuffle for RGB formats, else the
    BT.709 matrix in ``colour_range`` (swscale; chroma subsampled as the format asks).

    The frame carries the colour tags too (with ``transfer``): some encoders (prores_ks) write the
    frame's, not the stream's, into the bitstream."""
    import av

    from .codecs import is_rgb

    fmt = "rgb24" if codes.dtype == np.uint8 else "rgb48le"
    frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(codes), format=fmt)
    if is_rgb(pix_fmt):
        out = frame.reformat(format=pix_fmt)
    else:
        out = frame.reformat(format=pix_fmt, dst_colorspace="ITU709",
                             dst_color_range="MPEG" if colour_range == "limited" else "JPEG", threads=threads)
    if transfer is not None:
        for key, value in colour_tags(transfer, colour_range, is_rgb(pix_fmt)).items():
            setattr(out, key, value)
    else:
        out.color_range = TAGS["range"][colour_range]
    return out


def frame_planes(frame) -> list[np.ndarray]:
    """The planes of an ``av.VideoFrame`` as 2-D arrays (uint8, or uint16 above 8 bits), row padding cut off
    (a packed format such as bgr0 is one plane of width × bytes a pixel)."""
    fmt = frame.format
    dtype = np.uint16 if fmt.components[0].bits > 8 else np.uint8
    size = np.dtype(dtype).itemsize
    packed = len(frame.planes) == 1 and len(fmt.components) > 1
    out = []
    for plane in frame.planes:
        row = plane.line_size // size
        width = plane.width * (fmt.padded_bits_per_pixel // 8 // size if packed else 1)
        out.append(np.frombuffer(plane, dtype=dtype).reshape(-1, row)[: plane.height, :width])
    return out
