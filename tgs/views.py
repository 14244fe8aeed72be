"""The views tgs_interp renders per frame: cube faces, stereo eyes, pitch offset.

All geometry follows ../shared/CONVENTIONS.md. A rig's basis is the matrix
whose columns are its world (right, up, forward); a view's basis is the rig's
basis times the view's turn in rig-local coordinates (x right, y up, z
forward), and its CamH/CamP/CamB come from :func:`projections.camera.basis_to_angles`,
so faces are right also when the rig is pitched or banked.

Example
-------
>>> h, p, b = face_angles(0.0, 0.0, 0.0, "r")
>>> round(h, 6), round(p, 6), round(b, 6)
(90.0, 0.0, 0.0)
"""
from __future__ import annotations

import math

import numpy as np

from projections.camera import basis_to_angles, camera_basis

from .errors import TgsError

__all__ = ["FACE_TURNS", "CUBE_ORDER", "cube_faces", "rig_basis", "view_angles", "face_angles",
           "stereo_positions", "stereo_widen", "exact_zero_parallax"]

# Face → (right, up, forward) in rig-local coordinates, read off CONVENTIONS.md's table:
# a face pixel (a, b) looks along a·right + b·up + forward.
FACE_TURNS: dict[str, tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]]] = {
    "f": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "r": ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
    "b": ((-1, 0, 0), (0, 1, 0), (0, 0, -1)),
    "l": ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),
    "t": ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    "d": ((1, 0, 0), (0, 0, 1), (0, -1, 0)),
}
CUBE_ORDER = ("f", "r", "b", "l", "t", "d")


def cube_faces(count: int, tilt: float = 0.0) -> tuple[str, ...]:
    """The faces of a 5- or 6-face rig; five drop ``d`` for tilts ≤ 45° and ``b`` above.

    >>> cube_faces(5), cube_faces(5, tilt=60.0)
    (('f', 'r', 'b', 'l', 't'), ('f', 'r', 'l', 't', 'd'))
    """
    from projections.rigs import fisheye_faces  # one rule for every package (CONVENTIONS.md)

    if count not in (5, 6):
        raise TgsError(f"cube views must be 5 or 6, got {count}")
    try:
        return fisheye_faces(180.0, tilt, count)
    except ValueError as exc:
        raise TgsError(f"-c 5 with pitch offset {tilt:g}: {exc}; use -c 6") from None


def rig_basis(heading: float, pitch: float, bank: float, pitch_offset: float = 0.0) -> np.ndarray:
    """3×3 matrix with columns (right, up, forward) of the rig, its nose pitched down by ``pitch_offset``.

    The offset turns the rig about its own right axis (after bank), the way a
    dome tilted by ``pitch_offset`` leans its zenith toward the front.

    >>> np.allclose(rig_basis(30.0, 10.0, 0.0, 25.0), np.stack(camera_basis(30.0, -15.0, 0.0), axis=1))
    True
    """
    m = np.stack(camera_basis(heading, pitch, bank), axis=1)
    if pitch_offset:
        q = math.radians(pitch_offset)
        # local turn: forward → (0, −sin q, cos q), up → (0, cos q, sin q)
        turn = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(q), -math.sin(q)], [0.0, math.sin(q), math.cos(q)]])
        m = m @ turn
    return m


def view_angles(rig: np.ndarray, face: str = "f") -> tuple[float, float, float]:
    """(heading, pitch, bank) of a face of the rig with basis ``rig``."""
    try:
        turn = np.array(FACE_TURNS[face], dtype=float).T
    except KeyError:
        raise TgsError(f"unknown cube face {face!r}; expected one of {', '.join(CUBE_ORDER)}") from None
    m = rig @ turn
    h, p, b = basis_to_angles(m[:, 0], m[:, 1], m[:, 2])
    # snap float noise (239.99999999999994, -0.0) so the scripts read cleanly; 1e-9° is far below a pixel
    return (round(h, 9) % 360.0) + 0.0, round(p, 9) + 0.0, round(b, 9) + 0.0


def face_angles(heading: float, pitch: float, bank: float, face: str,
                pitch_offset: float = 0.0) -> tuple[float, float, float]:
    """CamH/CamP/CamB of cube face ``face`` of a rig aimed at (heading, pitch, bank).

    >>> [round(v, 6) for v in face_angles(0.0, 0.0, 0.0, "t")]
    [0.0, 90.0, 0.0]
    """
    if face == "f" and not pitch_offset:
        return heading, pitch, bank
    return view_angles(rig_basis(heading, pitch, bank, pitch_offset), face)


def stereo_positions(position, rig: np.ndarray, eye_separation: float):
    """(left, right) eye positions: ∓e/2 along the rig's right vector (parallel cameras)."""
    p = np.asarray(position, dtype=float)
    r = rig[:, 0]
    left = p - 0.5 * eye_separation * r
    right = p + 0.5 * eye_separation * r
    return tuple(float(v) for v in left), tuple(float(v) for v in right)


def stereo_widen(width: int, fov: float, eye_separation: float, zero_parallax: float) -> tuple[int, float, int]:
    """(render width W + D, render fov θ', crop D) of CONVENTIONS.md's render-wider-then-crop route.

    Written here rather than imported so that tgs depends on the committed
    camera model only; it is the same formula as ``projections.stereo``.

    >>> stereo_widen(1000, 90.0, 1.0, 50.0)[::2]
    (1010, 10)
    """
    if width < 1:
        raise TgsError(f"--width must be a positive number of pixels, got {width}")
    if not zero_parallax > 0:
        raise TgsError(f"--zero-parallax must be a positive distance, got {zero_parallax}")
    t = math.tan(math.radians(fov) / 2.0)
    d = int(round(width * eye_separation / (2.0 * zero_parallax * t)))
    wide = math.degrees(2.0 * math.atan(t * (width + d) / width))
    if wide >= 180.0:
        raise TgsError(f"stereo widening needs a field of view of {wide:.1f}° (≥ 180°): "
                       "use a smaller eye separation or a larger zero-parallax distance")
    return width + d, wide, d


def exact_zero_parallax(width: int, fov: float, crop: int, eye_separation: float) -> float:
    """The zero-parallax distance W·e/(2·D·t) that the rounded crop D really gives (inf for D = 0)."""
    if crop == 0:
        return math.inf
    return width * eye_separation / (2.0 * crop * math.tan(math.radians(fov) / 2.0))
