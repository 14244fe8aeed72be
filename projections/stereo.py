"""Stereo pairs by render-wider-then-crop (docs/conventions.md, "Stereo pairs").

With final width W, horizontal aperture θ, t = tan(θ/2), eye separation e and
zero-parallax distance f, each eye is rendered D = round(W·e / (2·f·t)) columns
wider with aperture θ' = 2·atan(t·(W + D)/W); the left eye loses D columns on
its left, the right eye D columns on its right. The cropped window of the left
eye is then centred at local x/z = t·D/W, i.e. an off-axis camera with
``shift = (+D/W, 0)`` (the right eye ``-D/W``), and a point on the rig's axis at
the exact zero-parallax distance W·e/(2·D·t) lands on the same pixel in both.

Example
-------
>>> w = stereo_widen(1920, 60.0, 0.065, 3.0)
>>> w.width - 1920 == w.crop
True
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .errors import ProjectionError

__all__ = ["StereoWiden", "stereo_widen", "stereo_crop", "exact_zero_parallax"]


class StereoWiden(NamedTuple):
    """What to render for one eye: ``width`` columns at ``aperture`` degrees, then drop ``crop`` columns."""

    width: int
    aperture: float
    crop: int


def _check(width: int, aperture: float, eye_separation: float, zero_parallax: float) -> None:
    if int(width) != width or width < 1:
        raise ProjectionError(f"stereo width must be a positive integer, got {width!r}")
    if not (0.0 < aperture < 180.0):
        raise ProjectionError(f"stereo aperture must be in (0, 180) degrees, got {aperture!r}")
    if eye_separation < 0.0:
        raise ProjectionError(f"eye separation must be >= 0 m, got {eye_separation!r}")
    if not zero_parallax > 0.0:
        raise ProjectionError(f"zero-parallax distance must be > 0 m, got {zero_parallax!r}")


def stereo_widen(width: int, aperture: float, eye_separation: float, zero_parallax: float) -> StereoWiden:
    """Render width, render aperture and crop columns of the crop route.

    Parameters
    ----------
    width : int
        Final width W of each eye's image in pixels.
    aperture : float
        Final horizontal aperture θ in degrees.
    eye_separation : float
        Distance e between the eyes (metres).
    zero_parallax : float
        Distance f at which objects appear on the screen plane (metres).

    Returns
    -------
    StereoWiden
        ``(width, aperture, crop)``: W + D, θ' and D.

    Examples
    --------
    >>> stereo_widen(1000, 90.0, 1.0, 50.0)
    StereoWiden(width=1010, aperture=90.57..., crop=10)
    """
    _check(width, aperture, eye_separation, zero_parallax)
    t = math.tan(math.radians(aperture) / 2.0)
    d = int(round(width * eye_separation / (2.0 * zero_parallax * t)))
    wide = 2.0 * math.degrees(math.atan(t * (width + d) / width))
    if wide >= 180.0:
        raise ProjectionError(
            f"stereo crop needs a render aperture of {wide:.1f} degrees (>= 180): "
            f"reduce the eye separation or increase the zero-parallax distance"
        )
    return StereoWiden(int(width + d), wide, d)


def exact_zero_parallax(width: int, aperture: float, crop: int, eye_separation: float) -> float:
    """The zero-parallax distance W·e/(2·D·t) that a rounded crop D really gives (inf for D = 0)."""
    if crop == 0:
        return math.inf
    t = math.tan(math.radians(aperture) / 2.0)
    return width * eye_separation / (2.0 * crop * t)


def stereo_crop(left: np.ndarray, right: np.ndarray, crop: int) -> tuple[np.ndarray, np.ndarray]:
    """Drop ``crop`` columns from the left of the left eye and the right of the right eye.

    Parameters
    ----------
    left, right : ndarray
        (H, W + D[, C]) images of the widened eyes, same shape.
    crop : int
        D, the third item of :func:`stereo_widen`.

    Returns
    -------
    tuple of ndarray
        The (H, W[, C]) eyes (views into the inputs; copy if you need to own them).

    Examples
    --------
    >>> import numpy as np
    >>> l, r = stereo_crop(np.arange(5)[None], np.arange(5)[None], 2)
    >>> l.tolist(), r.tolist()
    ([[2, 3, 4]], [[0, 1, 2]])
    """
    left, right = np.asarray(left), np.asarray(right)
    if left.shape != right.shape:
        raise ProjectionError(f"stereo eyes differ in shape: left {left.shape}, right {right.shape}")
    if left.ndim < 2:
        raise ProjectionError(f"stereo eyes must be (H, W[, C]) images, got shape {left.shape}")
    crop = int(crop)
    if crop < 0 or crop >= left.shape[1]:
        raise ProjectionError(f"cannot crop {crop} columns from eyes {left.shape[1]} wide")
    w = left.shape[1] - crop
    return left[:, crop:], right[:, :w]
