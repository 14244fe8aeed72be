"""Cube faces, pitch offset and stereo eyes against CONVENTIONS.md, computed independently here."""
from __future__ import annotations

import math

import numpy as np
import pytest

from projections.camera import camera_basis
from tgs import TgsError, cube_faces, face_angles, rig_basis, stereo_widen
from tgs.views import stereo_positions

# CONVENTIONS.md's table, written out literally: local direction of face pixel (a, b).
TABLE = {
    "f": lambda a, b: (a, b, 1.0),
    "r": lambda a, b: (1.0, b, -a),
    "b": lambda a, b: (-a, b, -1.0),
    "l": lambda a, b: (-1.0, b, a),
    "t": lambda a, b: (a, 1.0, -b),
    "d": lambda a, b: (a, -1.0, b),
}
SAMPLES_AB = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-0.7, 0.3), (0.5, -0.9)]


def world_of_local(h, p, b, local):
    r, u, f = camera_basis(h, p, b)
    return local[0] * r + local[1] * u + local[2] * f


@pytest.mark.parametrize("rig", [(0.0, 0.0, 0.0), (75.0, 30.0, 0.0), (200.0, -40.0, 25.0), (10.0, 89.0, -60.0),
                                 (330.0, -90.0, 0.0)])
@pytest.mark.parametrize("face", list(TABLE))
def test_face_pixels_match_table_for_pitched_banked_rig(rig, face):
    fh, fp, fb = face_angles(*rig, face)
    for a, b in SAMPLES_AB:
        expected = world_of_local(*rig, TABLE[face](a, b))
        got = world_of_local(fh, fp, fb, (a, b, 1.0))
        assert np.allclose(got, expected, atol=1e-9), (face, a, b, got, expected)


def test_level_rig_faces_are_heading_and_pitch_turns():
    # the table's last column, for a level rig heading 30
    got = {f: tuple(round(v, 9) for v in face_angles(30.0, 0.0, 0.0, f)) for f in TABLE}
    assert got["f"] == (30.0, 0.0, 0.0) and got["r"] == (120.0, 0.0, 0.0)
    assert got["b"] == (210.0, 0.0, 0.0) and got["l"] == (300.0, 0.0, 0.0)
    assert got["t"][1] == 90.0 and got["d"][1] == -90.0
    # top: image top points back (local up = −forward of the rig); down: image top points to the front
    r, u, f = camera_basis(*got["t"])
    assert np.allclose(u, -camera_basis(30.0, 0.0, 0.0)[2])
    r, u, f = camera_basis(*got["d"])
    assert np.allclose(u, camera_basis(30.0, 0.0, 0.0)[2])


def test_pitched_rig_face_is_not_a_heading_offset():
    h, p, b = face_angles(0.0, 40.0, 0.0, "r")
    # the rig's right is level (1, 0, 0): the right face looks there, and its image up is the rig's up
    r, u, f = camera_basis(h, p, b)
    assert np.allclose(f, (1.0, 0.0, 0.0)) and np.allclose(u, camera_basis(0.0, 40.0, 0.0)[1])
    assert abs(b) == pytest.approx(40.0)


def test_pitch_offset_leans_the_zenith_forward():
    q = 25.0
    # bank 0: the same as pitching the camera down by q
    assert np.allclose(rig_basis(30.0, 10.0, 0.0, q), np.stack(camera_basis(30.0, 10.0 - q, 0.0), axis=1))
    # banked rig: by hand, up' = cos q·up + sin q·forward, forward' = cos q·forward − sin q·up, right unchanged
    r, u, f = camera_basis(80.0, 5.0, 30.0)
    c, s = math.cos(math.radians(q)), math.sin(math.radians(q))
    m = rig_basis(80.0, 5.0, 30.0, q)
    assert np.allclose(m[:, 0], r) and np.allclose(m[:, 1], c * u + s * f) and np.allclose(m[:, 2], c * f - s * u)
    # faces of the offset rig are faces of that basis
    for face in TABLE:
        fh, fp, fb = face_angles(80.0, 5.0, 30.0, face, pitch_offset=q)
        for a, b in SAMPLES_AB:
            local = TABLE[face](a, b)
            expected = local[0] * m[:, 0] + local[1] * m[:, 1] + local[2] * m[:, 2]
            assert np.allclose(world_of_local(fh, fp, fb, (a, b, 1.0)), expected, atol=1e-9)


def test_five_faces():
    assert cube_faces(6) == ("f", "r", "b", "l", "t", "d")
    assert cube_faces(5, 0.0) == ("f", "r", "b", "l", "t") and cube_faces(5, 45.0)[-1] == "t"
    assert "b" not in cube_faces(5, 46.0) and "d" in cube_faces(5, 46.0)
    with pytest.raises(TgsError):
        cube_faces(4)


def test_stereo_positions_and_widening():
    rig = rig_basis(90.0, 0.0, 0.0)  # looking east: right is −y (south)
    left, right = stereo_positions((10.0, 20.0, 5.0), rig, 2.0)
    assert np.allclose(left, (10.0, 21.0, 5.0)) and np.allclose(right, (10.0, 19.0, 5.0))
    # CONVENTIONS.md: D = round(W·e/(2·f·t)), θ' = 2·atan(t·(W+D)/W)
    w, wide, d = stereo_widen(1000, 90.0, 1.0, 50.0)
    assert (w, d) == (1010, 10) and wide == pytest.approx(2 * math.degrees(math.atan(1.01)))
    # an absurd crop is refused by the render width it would need (before the aperture reaches 180°)
    with pytest.raises(TgsError, match="over the 65536-pixel limit"):
        stereo_widen(100, 170.0, 1e9, 1e-9)
