"""How big the numbers in a script and the outputs of tgs_interp may be.

Every limit is far beyond any real animation and far below what would
overflow a float, lose integer precision or exhaust memory, so a script or
option past one is a mistake (or a mutated file) and is refused, naming the
limit, before anything is allocated.

Example
-------
>>> check_frame_number(120, "InitAnim start frame")
>>> check_frame_number(10**17, "InitAnim start frame")
Traceback (most recent call last):
...
tgs.errors.TgsError: InitAnim start frame 100000000000000000 is out of range: frame numbers go from 0 to 9999999
"""
from __future__ import annotations

from .errors import TgsError

__all__ = ["MAX_NUMBER", "MAX_FRAME_NUMBER", "MAX_FRAMES", "MAX_IMAGES", "MAX_SCRIPT_BYTES", "MIN_ZOOM",
           "MAX_ZOOM", "MAX_WIDTH", "check_frame_number"]

#: Largest magnitude of any number a script gives (positions, angles, zoom, exposure, clouds).
#: 1e9 terrain units is a million times a 8193-point terrain; angles wrap long before.
MAX_NUMBER = 1e9
#: Frame numbers (InitAnim's start and every frame after it): seven digits.
MAX_FRAME_NUMBER = 9_999_999
#: Animation frames one run may tween (first to last keyframe): over an hour at 25 fps.
MAX_FRAMES = 100_000
#: Images one tgs_interp run may plan (frames × views); each costs about 8 KB while planning.
MAX_IMAGES = 100_000
#: Largest script file read (real scripts are kilobytes).
MAX_SCRIPT_BYTES = 64 * 1024 * 1024
#: Zoom range of a keyframe: fov from 179.9998° down to 0.0001°.
MIN_ZOOM, MAX_ZOOM = 1e-6, 1e6
#: Largest image width (--width): Terragen Classic renders far smaller images.
MAX_WIDTH = 65_536


def check_frame_number(frame: int, what: str, file: str | None = None, line: int | None = None) -> None:
    """Raise :class:`TgsError` unless ``0 ≤ frame ≤ MAX_FRAME_NUMBER``."""
    if not 0 <= frame <= MAX_FRAME_NUMBER:
        raise TgsError(file, line, f"{what} {frame} is out of range: frame numbers go from 0 to {MAX_FRAME_NUMBER}")
