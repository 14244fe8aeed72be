"""A PNG encoder for the page's pictures (8-bit RGB/RGBA/grey from memory; no imaging stack needed).

Example
-------
>>> import numpy as np
>>> encode_png(np.zeros((2, 3, 3), np.uint8))[:8]
b'\\x89PNG\\r\\n\\x1a\\n'
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

from projections.imageio import linear_to_srgb

from .errors import StudioInputError

__all__ = ["encode_png", "to_display"]

_COLOUR_TYPE = {1: 0, 3: 2, 4: 6}  # channels → PNG colour type (grey, RGB, RGBA)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(pixels: np.ndarray, level: int = 1) -> bytes:
    """PNG bytes of an (H, W[, C]) uint8 image, C in 1, 3, 4 (row 0 at the top)."""
    px = np.asarray(pixels)
    if px.ndim == 2:
        px = px[..., None]
    if px.dtype != np.uint8 or px.ndim != 3 or px.shape[2] not in _COLOUR_TYPE:
        raise StudioInputError("pixels", f"expected an (H, W[, 1|3|4]) uint8 image, got {px.dtype} {px.shape}")
    h, w, c = px.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), np.ascontiguousarray(px).reshape(h, w * c)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, _COLOUR_TYPE[c], 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level))
            + _chunk(b"IEND", b""))


def to_display(linear_rgb: np.ndarray) -> np.ndarray:
    """Linear RGB → 8-bit sRGB (clipped)."""
    return (np.clip(linear_to_srgb(np.clip(linear_rgb, 0.0, 1.0)), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
