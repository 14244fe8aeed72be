"""tgs_interp's options: the original's -n -c -s -p -f -z and ours, each checked against its range.

Example
-------
>>> InterpOptions(tweens=24, cube=6, split=6).validate()
>>> InterpOptions(tweens=-1).validate()
Traceback (most recent call last):
...
tgs.errors.TgsOptionError: -n: expected a whole number of tweens from 0 to 99999, got -1
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from .errors import TgsOptionError
from .limits import MAX_FRAMES, MAX_NUMBER, MAX_WIDTH

__all__ = ["InterpOptions", "SPLIT_MODES"]

SPLIT_MODES = (0, 1, 2, 6)


def _is_whole(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def _finite(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class InterpOptions:
    """tgs_interp's options (the original's -n -c -s -p -f -z and ours).

    ``tweens`` frames between keyframes; ``cube`` 5 or 6 faces; ``eye_separation``
    for stereo pairs; ``pitch_offset`` pitches the rig's nose down (degrees);
    ``split`` 0/1/2/6; ``height`` is added to every camera z; ``width`` and
    ``zero_parallax`` widen the stereo eyes for the later crop; ``interp``
    "spline" or "linear"; ``constant_speed`` reparameterises by arc length;
    ``spacing`` metres per terrain unit (sidecar only); ``image_prefix`` is put
    before every InitAnim base name (a directory for the images, say);
    ``force_tween`` tweens a script whose frames are cube views of one place
    (refused otherwise: the in-between views belong to no face).
    """

    tweens: int = 1
    cube: int | None = None
    eye_separation: float | None = None
    pitch_offset: float = 0.0
    split: int = 0
    height: float = 0.0
    width: int | None = None
    zero_parallax: float | None = None
    interp: str = "spline"
    constant_speed: bool = False
    spacing: float = 30.0
    image_prefix: str = ""
    force_tween: bool = False

    def validate(self) -> None:
        """Raise :class:`TgsOptionError` for options that are out of range or do not go together."""
        if not _is_whole(self.tweens) or not 0 <= self.tweens < MAX_FRAMES:
            raise TgsOptionError("-n", f"expected a whole number of tweens from 0 to {MAX_FRAMES - 1}, got {self.tweens}")
        if self.cube not in (None, 5, 6):
            raise TgsOptionError("-c", f"expected 5 or 6 cube views, got {self.cube}")
        if self.eye_separation is not None and not (_finite(self.eye_separation)
                                                    and 0 < self.eye_separation <= MAX_NUMBER):
            raise TgsOptionError("-s", f"expected an eye separation: a positive distance up to {MAX_NUMBER:.0e} "
                                       f"terrain units, got {self.eye_separation}")
        if self.cube is not None and self.eye_separation is not None:
            raise TgsOptionError("-c", "cannot be combined with -s: parallel stereo cubes do not make a correct "
                                       "stereo dome")
        if self.split not in SPLIT_MODES:
            raise TgsOptionError("-f", f"expected split mode 0, 1, 2 or 6, got {self.split}")
        if self.split == 2 and self.eye_separation is None:
            raise TgsOptionError("-f 2", "one file per eye needs stereo pairs (-s)")
        if self.split == 6 and self.cube is None:
            raise TgsOptionError("-f 6", "one file per cube face needs cube views (-c 5 or -c 6)")
        if (self.width is None) != (self.zero_parallax is None):
            raise TgsOptionError("--width/--zero-parallax", "go together (stereo widening needs both)")
        if self.width is not None and self.eye_separation is None:
            raise TgsOptionError("--width/--zero-parallax", "widen stereo pairs and need -s")
        if self.width is not None and not (_is_whole(self.width) and 1 <= self.width <= MAX_WIDTH):
            raise TgsOptionError("--width", f"expected a number of pixels from 1 to {MAX_WIDTH}, got {self.width}")
        if self.zero_parallax is not None and not (_finite(self.zero_parallax)
                                                   and 0 < self.zero_parallax <= MAX_NUMBER):
            raise TgsOptionError("--zero-parallax", f"expected a positive distance up to {MAX_NUMBER:.0e} "
                                                    f"terrain units, got {self.zero_parallax}")
        if self.interp not in ("spline", "linear"):
            raise TgsOptionError("--interp", f"expected 'spline' or 'linear', got {self.interp!r}")
        if not (_finite(self.spacing) and 0 < self.spacing <= 1e6):
            raise TgsOptionError("--spacing", f"expected a positive number of metres up to 1e6, got {self.spacing}")
        if not (_finite(self.pitch_offset) and abs(self.pitch_offset) <= 180.0):
            raise TgsOptionError("-p", f"expected a pitch offset in degrees from -180 to 180, "
                                       f"got {self.pitch_offset}")
        if not (_finite(self.height) and abs(self.height) <= MAX_NUMBER):
            raise TgsOptionError("-z", f"expected a height offset in terrain units within "
                                       f"±{MAX_NUMBER:.0e}, got {self.height}")
        if not isinstance(self.image_prefix, str) or any(c == '"' or ord(c) < 32 for c in self.image_prefix):
            raise TgsOptionError("--image-prefix", "cannot contain double quotes or control characters")
