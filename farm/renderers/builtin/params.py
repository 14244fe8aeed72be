"""Indices into the renderer's packed scalar parameters (``P``), shared by the numba kernels."""
from __future__ import annotations

# Indices into the packed scalar parameters (``P``).
SUN_X, SUN_Y, SUN_Z = 0, 1, 2
SUN_R, SUN_G, SUN_B = 3, 4, 5
SHADOWS = 6
WATER_LEVEL = 7
HAS_WATER = 8
HAZE_DENSITY = 9
HAZE_HEIGHT = 10
HAZE_REF = 11
SNOW_LINE = 12
ROCK_COS = 13
BEACH = 14
EXPOSURE = 15
AMB_R, AMB_G, AMB_B = 16, 17, 18
HMIN, HMAX = 19, 20
SUN_COS = 21
SUN_DISC = 22
HAS_CMAP = 23
CMAP_SX, CMAP_SY = 24, 25
HAS_WMASK = 26
WM_SX, WM_SY = 27, 28
SURROUND = 29
NPARAMS = 30
