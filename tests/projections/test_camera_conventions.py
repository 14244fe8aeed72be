"""The camera basis against CONVENTIONS.md's numbers, written out by hand (not via camera_basis)."""
import math

import numpy as np
import pytest

from projections.camera import Camera, basis_to_angles, camera_basis, fov_to_zoom, zoom_to_fov

c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))


def test_heading_zero_looks_north_and_ninety_east():
    r, u, f = camera_basis(0, 0, 0)
    assert np.allclose(f, (0, 1, 0)) and np.allclose(r, (1, 0, 0)) and np.allclose(u, (0, 0, 1))
    r, u, f = camera_basis(90, 0, 0)
    assert np.allclose(f, (1, 0, 0)) and np.allclose(r, (0, -1, 0)) and np.allclose(u, (0, 0, 1))


def test_positive_pitch_looks_up():
    r, u, f = camera_basis(0, 30, 0)
    assert np.allclose(f, (0, c30, s30)) and np.allclose(u, (0, -s30, c30))
    assert np.allclose(camera_basis(0, -90, 0)[2], (0, 0, -1))


def test_positive_bank_puts_the_right_side_down():
    r, u, f = camera_basis(0, 0, 30)
    assert np.allclose(r, (c30, 0, -s30)) and np.allclose(u, (s30, 0, c30)) and np.allclose(f, (0, 1, 0))


def test_zoom_one_is_ninety_degrees():
    assert zoom_to_fov(1.0) == pytest.approx(90.0) and fov_to_zoom(90.0) == pytest.approx(1.0)
    assert zoom_to_fov(2.0) == pytest.approx(2 * math.degrees(math.atan(0.5)))


def test_pixel_centres_follow_the_image_layout():
    # A 4x2 camera looking north, fov 90: column 0 is left (-x), row 0 is top (+z).
    cam = Camera(heading=0, fov=90, width=4, height=2)
    d = cam.local_directions()
    assert np.allclose(d[0, 0], (-0.75, 0.25, 1)) and np.allclose(d[1, 3], (0.75, -0.25, 1))
    world = cam.ray_directions()
    assert world[0, 0, 0] < 0 and world[0, 0, 2] > 0  # top-left looks west of north and up


@pytest.mark.parametrize("h,p,b", [(0, 0, 0), (123, -40, 17), (350, 89, -60), (45, -90, 0), (10, 90, 0)])
def test_angles_round_trip(h, p, b):
    got = basis_to_angles(*camera_basis(h, p, b))
    assert np.allclose(np.stack(camera_basis(*got)), np.stack(camera_basis(h, p, b)), atol=1e-9)
