"""Shared fixtures: small deterministic terrains with known shapes."""
from __future__ import annotations

import numpy as np
import pytest

from terrain.heightfield import Heightfield


def spectral_terrain(n: int, seed: int = 1, beta: float = 2.2, height: float = 600.0) -> np.ndarray:
    """A rough fBm-like heightfield (n×n, metres) by spectral synthesis; deterministic for a seed."""
    rng = np.random.default_rng(seed)
    kx = np.fft.fftfreq(n)[None, :]
    ky = np.fft.fftfreq(n)[:, None]
    k = np.sqrt(kx**2 + ky**2)
    k[0, 0] = 1.0
    spec = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) / k ** (beta / 2 + 1)
    spec[0, 0] = 0.0
    h = np.fft.ifft2(spec).real
    return ((h - h.min()) / (h.max() - h.min()) * height).astype(np.float32)


@pytest.fixture(scope="session")
def rough_hf() -> Heightfield:
    return Heightfield(spectral_terrain(129, seed=3, height=800.0), spacing=30.0, origin=(100.0, -50.0))
