"""Synthetic frames for the delivery tests: small real image files, written once per session.

The pictures are smooth gradients with a moving soft disc (content a video codec treats like a
rendered sky), so quality floors are tested on pictures of the kind they are meant for.
"""
from __future__ import annotations

import os

import numpy as np
import pytest


def synthetic(i: int, width: int = 64, height: int = 64, frames: int = 30) -> np.ndarray:
    """Frame ``i``: linear RGB in [0, 1], float32 (H, W, 3)."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    u, v = x / max(width - 1, 1), y / max(height - 1, 1)
    t = i / frames
    cx, cy = 0.25 + 0.5 * t, 0.5 + 0.2 * np.sin(2 * np.pi * t)
    disc = np.exp(-(((u - cx) ** 2 + (v - cy) ** 2) / 0.02))
    r = 0.15 + 0.6 * u * (1 - v) + 0.25 * disc
    g = 0.1 + 0.5 * v + 0.2 * disc
    b = 0.35 + 0.3 * np.cos(np.pi * u) * (1 - v) + 0.1 * disc
    return np.clip(np.stack([r, g, b], -1), 0.0, 1.0).astype(np.float32)


def write_frames(folder, count: int, *, ext: str = ".png", bits: int = 8, width: int = 64, height: int = 64,
                 prefix: str = "f") -> list[str]:
    from projections.imageio import write_image

    os.makedirs(folder, exist_ok=True)
    paths = []
    for i in range(count):
        path = os.path.join(folder, f"{prefix}{i:04d}{ext}")
        pixels = synthetic(i, width, height, count)
        if ext == ".exr":
            write_image(path, pixels)
        else:
            write_image(path, pixels, bits=bits, encode_srgb=True)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def png_frames(tmp_path_factory) -> list[str]:
    """30 8-bit sRGB PNG frames, 64×64."""
    return write_frames(tmp_path_factory.mktemp("png8"), 30)


@pytest.fixture(scope="session")
def exr_frames(tmp_path_factory) -> list[str]:
    """30 linear float EXR frames, 64×64."""
    return write_frames(tmp_path_factory.mktemp("exr"), 30, ext=".exr")


@pytest.fixture(scope="session")
def png16_frames(tmp_path_factory) -> list[str]:
    """12 16-bit sRGB PNG frames, 64×64."""
    return write_frames(tmp_path_factory.mktemp("png16"), 12, bits=16)


@pytest.fixture(scope="session")
def tiff16_frames(tmp_path_factory) -> list[str]:
    """4 16-bit sRGB TIFF frames, 64×64."""
    return write_frames(tmp_path_factory.mktemp("tif16"), 4, ext=".tif", bits=16)


@pytest.fixture(scope="session")
def wide_frames(tmp_path_factory) -> list[str]:
    """8 PNG frames of 256×128 (DNxHR takes nothing smaller than 256×120)."""
    return write_frames(tmp_path_factory.mktemp("wide"), 8, width=256, height=128)
