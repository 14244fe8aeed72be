"""The views tgs_interp renders per frame: cube faces, stereo eyes, pitch offset.

All geometry follows docs/conventions.md. A rig's basis is the matrix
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
from projections.errors import ProjectionError
from projections.rigs import face_basis
from projections.stereo import exact_zero_parallax
from projections.stereo import stereo_widen as _stereo_widen

from .errors import TgsError, TgsOptionError
from .limits import MAX_WIDTH

__all__ = ["CUBE_ORDER", "cube_faces", "rig_basis", "view_angles", "face_angles",
           "stereo_positions", "stereo_widen", "exact_zero_parallax", "is_cube_view_script"]

CUBE_ORDER = ("f", "r", "b", "l", "t", "d")


def cube_faces(count: int, tilt: float = 0.0) -> tuple[str, ...]:
    """The faces of a 5- or 6-face rig; five drop ``d`` for tilts ≤ 45° and ``b`` above.

    >>> cube_faces(5), cube_faces(5, tilt=60.0)
    (('f', 'r', 'b', 'l', 't'), ('f', 'r', 'l', 't', 'd'))
    """
    from projections.rigs import fisheye_faces  # one rule for every package (docs/conventions.md)

    if count not in (5, 6):
        raise TgsError(None, None, f"cube views must be 5 or 6, got {count}")
    try:
        return fisheye_faces(180.0, tilt, count)
    except ValueError as exc:
        raise TgsOptionError("-c 5", f"with pitch offset {tilt:g}: {exc}; use -c 6") from None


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
    if face not in CUBE_ORDER:
        raise TgsError(None, None, f"unknown cube face {face!r}; expected one of {', '.join(CUBE_ORDER)}")
    # The face table lives in projections (one copy of docs/conventions.md's faces for every package).
    h, p, b = basis_to_angles(*face_basis(face, rig[:, 0], rig[:, 1], rig[:, 2]))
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
    """(render width W + D, render fov θ', crop D) of docs/conventions.md's render-wider-then-crop route.

    ``projections.stereo_widen`` with tgs_interp's option names in its errors.

    >>> stereo_widen(1000, 90.0, 1.0, 50.0)[::2]
    (1010, 10)
    """
    if width < 1:
        raise TgsOptionError("--width", f"expected a positive number of pixels, got {width}")
    if not zero_parallax > 0:
        raise TgsOptionError("--zero-parallax", f"expected a positive distance, got {zero_parallax}")
    # the crop grows as 1/zero_parallax: bound it here (projections.stereo_widen overflows on 1e-320)
    t = math.tan(math.radians(fov) / 2.0)
    crop = width * eye_separation / (2.0 * zero_parallax * t) if t > 0 else math.inf
    if not crop + width <= MAX_WIDTH:
        raise TgsOptionError("--zero-parallax", f"{zero_parallax:g} with -s {eye_separation:g} and --width {width} "
                                                f"would render each eye {crop + width:.6g} pixels wide, over the "
                                                f"{MAX_WIDTH}-pixel limit: give a larger zero-parallax distance")
    try:
        return tuple(_stereo_widen(width, fov, eye_separation, zero_parallax))
    except ProjectionError as exc:
        raise TgsError(None, None, str(exc)) from None


def is_cube_view_script(states) -> bool:
    """Whether a script's frames are the cube views of one position (a skybox script).

    True when every FRend is at the same place with zoom 1 (90°) and the views
    look along at least five different directions, each pair at right angles
    or opposite: the six views of the quadropolis and castle-game samples.
    Tweening such frames gives views between faces that belong to no face.

    >>> from tgs.state import FrameState
    >>> faces = [(0, 0), (90, 0), (180, 0), (270, 0), (0, 90), (0, -90)]
    >>> is_cube_view_script([FrameState(frame=i, heading=h, pitch=p) for i, (h, p) in enumerate(faces)])
    True
    >>> is_cube_view_script([FrameState(frame=i, heading=30.0 * i) for i in range(6)])
    False
    """
    if len(states) < 5 or len({s.position for s in states}) != 1:
        return False
    if any(abs(s.zoom - 1.0) > 1e-9 for s in states):
        return False
    dirs: list[np.ndarray] = []
    for s in states:
        fwd = np.asarray(camera_basis(s.heading, s.pitch, s.bank)[2], dtype=float)
        if not any(np.allclose(fwd, d, atol=1e-6) for d in dirs):
            dirs.append(fwd)
    if len(dirs) < 5:
        return False
    return all(abs(float(a @ b)) < 1e-6 or abs(float(a @ b) + 1.0) < 1e-6
               for i, a in enumerate(dirs) for b in dirs[i + 1:])
