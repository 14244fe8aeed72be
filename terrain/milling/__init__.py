"""CNC milling of a terrain model from a block: gouge-free raster toolpaths, G-code, a picture.

The model keeps the terrain's aspect and takes the largest footprint that fits
the stock's x/y size (less ``margin`` and the widest ball's reach on every side
when a margin is asked for), centred on the block; its lowest point lies
``base`` mm above the bottom of the stock, heights scaled like the plan times
``exaggeration``. G-code is in millimetres with X0 Y0 at the block's
south-west corner and Z0 at the top of the stock (cutting is Z < 0).

Z reference: roughing cuts away the whole stock top (nothing of it survives on
sunset.ter), so the finishing tool cannot be set on it. Every tool is set on
one surface no pass touches: the spoilboard under the block (called
Z = −stock height), or the untouched frame of stock top that ``margin`` leaves.

No-data cells are refused by default (``nodata="refuse"``, an error that counts
them); ``"fill"`` lays a membrane over each hole (:func:`fill_nodata`) and
``"skip"`` leaves the stock standing over them. Milled as they were, holes
would be pits down to the lowest height.

Gouge-free compensation: the tool tip's height at each sample position p (a
grid ``resolution`` mm apart at most, fitted so both edges in x and in y get a
line) is the highest point the ball must clear over its footprint,
``max_q S(q) + √(r² − |p − q|²) − r``, a grey dilation of the surface by a
sphere (:func:`tool_tip_surface`). Sampled like that, the guarantee holds only
at the samples, and between them a steep surface is gouged (0.17 mm on
sunset.ter at 0.25 mm). The planner therefore makes it hold for the continuous
(bilinear) terrain and for every point of every straight move: it takes the
exact maximum over each small cell (the terrain evaluated on the union of its
grid lines and the cell lines, bilinear on every piece), lets the ball clear
each cell at the cell's point nearest to p less a whole step (so both ends of a
move bound all of it), and rounds Z up. Cells are half a step wide. The price
is extra material of about 1.5·resolution·slope on steep ground; a finer
``resolution`` lowers it.

Two passes: roughing with a ball of ``rough_tool_radius`` in layers ``stepdown``
apart, leaving ``allowance`` mm, then finishing at ``stepover``. Both raster along
x in a zigzag and link lines along the edge at the gouge-free height; moves
between separate cuts rise to ``safe_height`` above the stock and rapid (G0).

Modules: :mod:`.settings` (what to mill), :mod:`.model` (scale, placement,
no-data, sampling), :mod:`.compensation` (gouge-free tip heights), :mod:`.plan`
(toolpaths), :mod:`.gcode`, :mod:`.simulate` (a material simulation to check
paths against), :mod:`.picture`.

Example
-------
>>> import numpy as np
>>> from terrain.heightfield import Heightfield
>>> hf = Heightfield(np.outer(np.hanning(33), np.hanning(33)) * 300, spacing=30.0)
>>> job = plan_milling(hf, MillSettings(stock=(60, 60, 30), tool_radius=2, resolution=0.5, stepover=1))
>>> job.gcode().splitlines()[0]
'(tgs-farm terrain milling job)'
"""
from __future__ import annotations

from .compensation import tool_tip_surface
from .model import fill_nodata
from .picture import render_toolpath
from .plan import MillJob, MillPass, plan_milling, write_gcode
from .settings import MillSettings
from .simulate import simulate_cut

__all__ = ["MillSettings", "MillPass", "MillJob", "plan_milling", "tool_tip_surface", "simulate_cut", "write_gcode",
           "render_toolpath", "fill_nodata"]
