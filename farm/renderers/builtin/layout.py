"""Indices of the drawn-feature and style parameters in the packed ``P``, after :mod:`.params`' scalars.

``P`` is one float64 array: the scalars of :mod:`.params` (``0 … NPARAMS-1``),
then these (``NPARAMS … NSCALARS-1``), then variable-length blocks (the segment
records, their grid, the colour ramp) whose offsets live in the scalars. Keeping
everything in ``P`` leaves ``kernel._shade``'s signature as it was, so every caller
of ``_shade`` (the pinhole loop and the ODS rays) draws the same features.
"""
from __future__ import annotations

from .params import NPARAMS

PIX_ANGLE = NPARAMS  # radians per pixel on axis (footprint = distance × this); 0: no antialiasing by footprint
# line segments draped on the ground (overlays, mesh wireframe)
SEG_N = NPARAMS + 1  # number of segments (0: none)
SEG_OFF = NPARAMS + 2  # offset of the segment records (SEG_REC floats each)
GRID_OFF = NPARAMS + 3  # offset of the grid levels' table (GRID_LEVEL floats each, finest first)
GRID_LEVELS = NPARAMS + 4  # how many levels (cells 4 times as wide each)
GRID_X0 = NPARAMS + 6  # the grids' south-west corner (local metres)
GRID_Y0 = NPARAMS + 7
SEG_HW_M = NPARAMS + 9  # largest half width in metres, and in pixels
SEG_HW_PX = NPARAMS + 10
# hypsometric tint: a ramp of RAMP_N linear colours from RAMP_LO to RAMP_HI metres
RAMP_N = NPARAMS + 11
RAMP_OFF = NPARAMS + 12
RAMP_LO = NPARAMS + 13
RAMP_HI = NPARAMS + 14
# contours every CONT_STEP metres (0: none); every CONT_INDEX-th is an index contour
CONT_STEP = NPARAMS + 15
CONT_INDEX = NPARAMS + 16
CONT_WIDTH = NPARAMS + 17  # pixels; index contours CONT_INDEX_W times as wide
CONT_INDEX_W = NPARAMS + 18
CONT_R, CONT_G, CONT_B, CONT_A = NPARAMS + 19, NPARAMS + 20, NPARAMS + 21, NPARAMS + 22
CONT_BANDS = NPARAMS + 23  # 1: bands (the tint quantised per step) as well as lines
HAS_PAINT = NPARAMS + 24  # the ground texture's channels 3-6 hold a premultiplied RGBA paint layer
FLAT = NPARAMS + 25  # 1: no value noise on the ground colour (maps: tint, orthophoto)
# Earth curvature: the ground was lowered by CURV·((x - CURV_X)² + (y - CURV_Y)²) (CURV = 1/2R; 0: none)
CURV, CURV_X, CURV_Y = NPARAMS + 26, NPARAMS + 27, NPARAMS + 28
# a pinhole camera's right, up and forward (world) for exact footprints off axis; all 0: a ray camera
CAM_RX, CAM_RY, CAM_RZ = NPARAMS + 29, NPARAMS + 30, NPARAMS + 31
CAM_UX, CAM_UY, CAM_UZ = NPARAMS + 32, NPARAMS + 33, NPARAMS + 34
CAM_FX, CAM_FY, CAM_FZ = NPARAMS + 35, NPARAMS + 36, NPARAMS + 37
NSCALARS = NPARAMS + 38

#: floats per grid level in its table: offset (from the table) of its cells' start indices (nx·ny + 1, then
#: the items: segment numbers), nx, ny, cell size
GRID_LEVEL = 4
#: floats per segment record: x0 y0, x1-x0 y1-y0, r g b a, half width, pixels (0/1), index (its place in the
#: input, for the drawing order), 1/length² (0 for a point)
SEG_REC = 12
