"""The job as G-code text: metric, absolute, X0 Y0 at the block's south-west corner, Z0 on its top.

Roughing removes the whole top of the block (on sunset.ter nothing of it survives),
so the finishing tool cannot be set on it. Every tool's Z is therefore set on a
surface no pass touches, the same one for all tools so both passes share one
frame: the spoilboard under the block (Z = −stock height), or, with a
``margin``, the untouched frame of stock top around the model (Z = 0).
"""
from __future__ import annotations

import math
import typing

if typing.TYPE_CHECKING:
    from .plan import MillJob

__all__ = ["gcode_text", "z_reference_note"]


def _up(z: float) -> float:
    """Round Z up to the G-code's 0.001 mm, never down into the model."""
    return math.ceil(z * 1000.0 - 1e-6) / 1000.0


def _touch_point(job: MillJob) -> tuple[float, float]:
    """A point in the middle of the west margin, where nothing is ever cut."""
    return 0.5 * job.settings.margin, 0.5 * job.settings.stock[1]


def z_reference_note(job: MillJob, tool: str = "every tool") -> str:
    """Where and how to set ``tool``'s Z, in words (no parentheses: G-code comments cannot nest)."""
    s = job.settings
    if job.z_reference == "stock top":
        x, y = _touch_point(job)
        return f"set Z0 for {tool} on the untouched stock top in the {s.margin:g} mm margin, e.g. at X{x:.3f} Y{y:.3f}"
    return (f"set Z for {tool} on the spoilboard beside the block, calling it Z{-s.stock[2]:.3f}: "
            f"roughing cuts away the whole stock top, so it cannot serve")


def gcode_text(job: MillJob) -> str:
    s = job.settings
    safe = s.safe_height
    mx, my, relief = job.size
    ox, oy = job.offset
    out = [
        "(tgs-farm terrain milling job)",
        f"(stock {s.stock[0]:g} x {s.stock[1]:g} x {s.stock[2]:g} mm; model {mx:.2f} x {my:.2f} mm, relief {relief:.2f} mm, "
        f"exaggeration {s.exaggeration:g}, scale {job.scale:.6g} mm/m)",
        f"(origin: X0 Y0 = south-west corner of the stock, the model's south-west corner at X{ox:.3f} Y{oy:.3f}; "
        f"Z0 = top of the stock, the spoilboard under it Z{-s.stock[2]:.3f})",
        f"(Z reference: {z_reference_note(job)}; give the block's measured size as the stock)",
    ]
    out += [f"(warning: {w})" for w in job.warnings]
    out += ["G21 G90 G17 G94", f"G0 Z{safe:.3f}"]
    tool_on = None
    for p in job.passes:
        cutter = (p.tool, p.tool_radius, p.angle)
        if tool_on is not None and not (tool_on[0] == p.tool and math.isclose(tool_on[1], p.tool_radius)
                                        and tool_on[2] == p.angle):
            out += ["M5", f"G0 Z{safe:.3f}",
                    f"M0 (change to a {p.cutter()}; {z_reference_note(job, 'it')})"]
            tool_on = None
        out.append(f"({p.name}: {p.describe()}, {len(p.cuts)} cuts)")
        if tool_on is None:
            out.append(f"M3 S{s.spindle:.0f}")
            tool_on = cutter
        for cut in p.cuts:
            x0, y0, z0 = cut[0]
            out.append(f"G0 X{x0:.3f} Y{y0:.3f}")
            out.append(f"G1 Z{_up(z0):.3f} F{s.plunge_feed:.0f}")
            first = True
            for x, y, z in cut[1:]:
                out.append(f"G1 X{x:.3f} Y{y:.3f} Z{_up(z):.3f}" + (f" F{s.feed:.0f}" if first else ""))
                first = False
            out.append(f"G0 Z{safe:.3f}")
    out += ["M5", f"G0 Z{safe:.3f}", "G0 X0 Y0", "M30", ""]
    return "\n".join(out)
