"""The camera state a script has at each FRend, and scripts built from states.

Semantics (Terragen Classic): a value not given keeps its earlier value; a
value never given is ``None`` (it then comes from the world file). The camera
is aimed either by angles (``CamH``/``CamP``) or by a target (``TarPos``):
after ``TarPos`` the target stays put and heading/pitch follow from camera →
target whenever the camera or the target moves; ``CamH``/``CamP``/``CamState``
go back to aiming by angles. Angles follow docs/conventions.md (heading
clockwise from +y, pitch positive up). A target straight above or below the
camera keeps the earlier heading. ``InitAnim "base", n`` makes the next FRend
frame ``n`` (frames count up by one per FRend); without InitAnim the first
frame is 1.

Example
-------
>>> from tgs.script import parse_script
>>> s = parse_script("CamPos 0 0 0\\nTarPos 1 1 0\\nFRend\\n")
>>> round(s.states()[0].heading, 6), s.states()[0].target
(45.0, (1.0, 1.0, 0.0))
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from projections.camera import camera_basis, direction_to_angles

from .errors import ScriptWarning, TgsError
from .script import DEFAULT_START_FRAME, Command, Comment, Line, Script

__all__ = ["FrameState", "run_script", "state_warnings", "script_from_states"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FrameState:
    """What the camera and sky are when an FRend renders.

    Positions are terrain units (script units). ``target`` is set while the
    camera is aimed by ``TarPos``. ``line`` is the FRend's line (not compared).
    """

    frame: int
    base: str | None = None
    position: Vec3 | None = None
    heading: float = 0.0
    pitch: float = 0.0
    bank: float = 0.0
    zoom: float = 1.0
    exposure: float | None = None
    sun: tuple[float, float] | None = None
    cloud_pos: tuple[float, float] | None = None
    cloud_vel: tuple[float, float] | None = None
    target: Vec3 | None = None
    line: int = field(default=0, compare=False)


def _aim(pos: Vec3 | None, target: Vec3, heading: float, pitch: float) -> tuple[float, float]:
    p = pos or (0.0, 0.0, 0.0)
    d = (target[0] - p[0], target[1] - p[1], target[2] - p[2])
    if math.hypot(d[0], d[1]) <= 1e-12 * max(1.0, abs(d[2])):
        if d[2] == 0.0:
            return heading, pitch
        return heading, (90.0 if d[2] > 0 else -90.0)
    return direction_to_angles(d)


def run_script(script: Script) -> list[FrameState]:
    """Run a script's commands and return the state at each FRend.

    :func:`state_warnings` lists what in the script is doubtful (a target set
    before any camera position, a zoom that is not positive).

    Examples
    --------
    >>> from tgs.script import parse_script
    >>> [s.frame for s in run_script(parse_script('InitAnim "x", 5\\nFRend\\nFRend'))]
    [5, 6]
    """
    states: list[FrameState] = []
    st = dict(frame=DEFAULT_START_FRAME, base=None, position=None, heading=0.0, pitch=0.0, bank=0.0,
              zoom=1.0, exposure=None, sun=None, cloud_pos=None, cloud_vel=None, target=None)
    for cmd in script.commands:
        name, a = cmd.name, cmd.args
        if name == "InitAnim":
            st["base"] = a[0]
            st["frame"] = a[1] if len(a) > 1 else DEFAULT_START_FRAME
        elif name == "CamPos":
            st["position"] = (a[0], a[1], a[2])
            if st["target"] is not None:
                st["heading"], st["pitch"] = _aim(st["position"], st["target"], st["heading"], st["pitch"])
        elif name == "TarPos":
            st["target"] = (a[0], a[1], a[2])
            st["heading"], st["pitch"] = _aim(st["position"], st["target"], st["heading"], st["pitch"])
        elif name == "CamH":
            st["heading"], st["target"] = a[0], None
        elif name == "CamP":
            st["pitch"], st["target"] = a[0], None
        elif name == "CamB":
            st["bank"] = a[0]
        elif name == "Zoom":
            st["zoom"] = a[0]
        elif name == "Exp":
            st["exposure"] = a[0]
        elif name == "SunDir":
            st["sun"] = (a[0], a[1])
        elif name == "CloudPos":
            st["cloud_pos"] = (a[0], a[1])
        elif name == "CloudVel":
            st["cloud_vel"] = (a[0], a[1])
        elif name == "CamState":
            st.update(position=(a[0], a[1], a[2]), heading=a[3], pitch=a[4], bank=a[5], zoom=a[6],
                      exposure=a[7], target=None)
        elif name == "FRend":
            states.append(FrameState(line=cmd.line, **st))
            st["frame"] += 1
    return states


def state_warnings(script: Script) -> list[ScriptWarning]:
    """Warnings about how a script aims and places its camera (besides unknown commands)."""
    out: list[ScriptWarning] = []
    pos_set = False
    zoom_bad = []
    for cmd in script.commands:
        if cmd.name in ("CamPos", "CamState"):
            pos_set = True
        elif cmd.name == "TarPos" and not pos_set:
            out.append(ScriptWarning("TarPos before any CamPos: aiming from the origin", script.file, cmd.line))
        if cmd.name == "Zoom" and cmd.args[0] <= 0:
            zoom_bad.append(cmd)
    for cmd in zoom_bad:
        out.append(ScriptWarning(f"Zoom {cmd.args[0]} is not positive", script.file, cmd.line))
    return out


def script_from_states(states: Sequence[FrameState], *, aim: str = "angles", init: bool = True,
                       header: Sequence[str] = (), target_distance: float = 1000.0) -> Script:
    """A script whose FRends reproduce ``states`` (only changed values are written).

    Parameters
    ----------
    states : sequence of FrameState
        The frames to render, in order. An ``InitAnim`` is written before the
        first state and wherever a state's ``base`` changes or its frame does
        not follow the previous one.
    aim : {"angles", "target"}
        Aim with CamH/CamP (exact) or with TarPos ``target_distance`` units
        ahead (straight up/down falls back to CamH/CamP, where TarPos cannot
        give the heading).
    init : bool
        Write InitAnim at all (False: the frames keep Terragen's numbering).
    header : sequence of str
        Comment lines written first.

    Examples
    --------
    >>> s = script_from_states([FrameState(frame=3, base="f.", position=(1.0, 2.0, 3.0), heading=10.0)])
    >>> print(s.to_text().replace("\\r\\n", "|"))
    InitAnim "f.", 3|CamPos 1, 2, 3|CamH 10|CamP 0|CamB 0|Zoom 1|FRend|
    """
    if aim not in ("angles", "target"):
        raise TgsError(None, None, f"aim must be 'angles' or 'target', got {aim!r}")
    lines: list[Line] = [Comment(h) for h in header]
    prev = FrameState(frame=DEFAULT_START_FRAME)
    first = True
    mode = "angles"
    for s in states:
        if init and (first or s.base != prev.base or s.frame != prev.frame + 1):
            lines.append(Command("InitAnim", (s.base or "", int(s.frame))))
        if s.position is not None and (first or s.position != prev.position):
            lines.append(Command("CamPos", tuple(float(v) for v in s.position)))
        vertical = abs(abs(s.pitch) - 90.0) < 1e-9
        if aim == "target" and s.position is not None and not vertical:
            _, _, fwd = camera_basis(s.heading, s.pitch, 0.0)
            tgt = tuple(float(p + target_distance * f) for p, f in zip(s.position, fwd))
            lines.append(Command("TarPos", tgt))
            mode = "target"
        else:
            if first or mode == "target" or s.heading != prev.heading:
                lines.append(Command("CamH", (float(s.heading),)))
            if first or mode == "target" or s.pitch != prev.pitch:
                lines.append(Command("CamP", (float(s.pitch),)))
            mode = "angles"
        if first or s.bank != prev.bank:
            lines.append(Command("CamB", (float(s.bank),)))
        if first or s.zoom != prev.zoom:
            lines.append(Command("Zoom", (float(s.zoom),)))
        for name, attr in (("Exp", "exposure"), ("SunDir", "sun"), ("CloudPos", "cloud_pos"),
                           ("CloudVel", "cloud_vel")):
            v = getattr(s, attr)
            if v is not None and (first or v != getattr(prev, attr)):
                lines.append(Command(name, (float(v),) if attr == "exposure" else tuple(float(x) for x in v)))
        lines.append(Command("FRend"))
        prev, first = s, False
    return Script(tuple(lines))
