"""A cloud layer (``render: {clouds: {...}}``): the settings and the deck's position per frame.

Light on purpose (no numba); the kernels are in :mod:`.accel` (``cloud_cover``,
``cloud_transmittance``) and are used by :mod:`.kernel`.

The deck is a thin layer at altitude ``height``. Its cloud amount at ground
position (x, y) metres is q = smoothstep(1 − c − s, 1 − c + s, F) with F a
2D fBm (value noise, ``octaves`` octaves, wavelength ``scale`` halving per
octave, amplitudes halving, normalised to [0, 1]) evaluated at
((x − ox)/scale, (y − oy)/scale), c the ``coverage`` and s the ``softness``.
A ray crossing the deck with direction cosine |d_z| is transmitted
T = exp(−density · q / |d_z|): the deck's shadow on the ground is T along the
sun ray, and a view ray sees the cloud's lit colour with opacity 1 − T.

Position (ox, oy): from a Terragen script (the camera's ``tgs:``), CloudPos is
the deck's position at frame 0 and CloudVel (speed, heading) its travel per
frame, both in terrain units like CamPos — so frame n has the deck at
CloudPos + n · speed · (sin heading, cos heading) (× the terrain spacing in
metres; a job with N tweens renders Terragen frame start + (f − start)/(N + 1)
as its frame f). The planner computes this (``jobs/plan.py``, ``_cloud_offsets``)
and hands it over as ``RenderRequest.clouds``. Otherwise the deck is at
``position`` + frame · ``velocity`` of these settings (:func:`settings_cloud_offset`).

Example
-------
>>> Clouds(coverage=0.4).validate()
[]
>>> [round(v, 6) for v in settings_cloud_offset(Clouds(position=(10.0, 20.0), velocity=(5.0, 90.0)), 4)]
[30.0, 20.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["Clouds", "settings_cloud_offset"]


@dataclass(frozen=True)
class Clouds:
    """A 2D fBm cloud deck: coverage, density, height; it moves by CloudPos/CloudVel of a script."""

    coverage: float = field(default=0.5, metadata={"doc": "share of the sky covered, 0 (none: the image is as without clouds) to 1"})
    height: float = field(default=2500.0, metadata={"doc": "altitude of the cloud deck in metres"})
    density: float = field(default=3.0, metadata={"doc": "optical depth of a full cloud seen straight up (3: 5% of the light gets through)"})
    scale: float = field(default=3000.0, metadata={"doc": "wavelength in metres of the largest cloud shapes"})
    octaves: int = field(default=5, metadata={"doc": "fBm octaves (each half the wavelength and amplitude of the one before)"})
    softness: float = field(default=0.12, metadata={"doc": "width of the clouds' edges in noise units (small: sharp edges)"})
    albedo: float = field(default=0.9, metadata={"doc": "brightness of the clouds' lit side"})
    shadows: bool = field(default=True, metadata={"doc": "the clouds shade the ground below them (along the sun ray)"})
    position: tuple[float, float] = field(default=(0.0, 0.0), metadata={"doc": "the deck's position [x, y] in metres at frame 0, when the camera does not come from a script (a script's CloudPos replaces it)"})
    velocity: tuple[float, float] = field(default=(0.0, 0.0), metadata={"doc": "[speed, heading]: metres per frame and the heading (degrees clockwise from north) the deck drifts toward, when the camera does not come from a script (a script's CloudVel replaces it)"})
    seed: int = field(default=0, metadata={"doc": "selects another cloud pattern"})

    def validate(self) -> list[tuple[str, str]]:
        problems = []

        def number(name, lo, hi, what):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and lo <= v <= hi):
                problems.append((name, f"expected {what}, got {v!r}"))

        number("coverage", 0.0, 1.0, "a share 0 to 1")
        number("height", -1e5, 1e5, "an altitude in metres")
        number("density", 0.0, 1e3, "an optical depth 0 to 1000")
        number("scale", 1e-3, 1e7, "a positive length in metres")
        number("softness", 1e-4, 1.0, "a width above 0 and at most 1")
        number("albedo", 0.0, 1.0, "a brightness 0 to 1")
        if not (isinstance(self.octaves, int) and 1 <= self.octaves <= 10):
            problems.append(("octaves", f"expected 1 to 10 octaves, got {self.octaves!r}"))
        for name in ("position", "velocity"):
            v = getattr(self, name)
            try:
                ok = len(v) == 2 and all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)
            except TypeError:
                ok = False
            if not ok:
                problems.append((name, f"expected two numbers, got {v!r}"))
        if not isinstance(self.seed, int):
            problems.append(("seed", f"expected a whole number, got {self.seed!r}"))
        return problems


def _travel(speed: float, heading: float) -> tuple[float, float]:
    h = math.radians(heading)
    return speed * math.sin(h), speed * math.cos(h)


def settings_cloud_offset(clouds: Clouds, frame: float) -> tuple[float, float]:
    """The deck's position in metres at ``frame`` from the settings' own position and velocity."""
    vx, vy = _travel(*clouds.velocity)
    return (float(clouds.position[0] + vx * frame), float(clouds.position[1] + vy * frame))
