"""Render-time sub-cell detail (farm/renderers/builtin/detail.py): exact hits on the displaced surface,
nothing changed when it is off, no dependence on the thread count, fading with distance."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from farm.renderers.builtin import BuiltinRenderer, prepare, render_heightfield
from farm.renderers.builtin import renderer as RD
from farm.renderers.builtin.accel import detail_height
from farm.renderers.builtin.detail import Detail
from projections.camera import Camera
from terrain.heightfield import Heightfield

from .conftest import spectral_terrain

DATA = os.path.join(os.path.dirname(__file__), "data")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
DETAIL = Detail(amplitude=4.0, octaves=4)


def _basis(cam: Camera):
    """(right, up, forward) by docs/conventions.md, written out here (independent of projections.camera)."""
    h, p, b = (math.radians(v) for v in (cam.heading, cam.pitch, cam.bank))
    f = np.array([math.sin(h) * math.cos(p), math.cos(h) * math.cos(p), math.sin(p)])
    r = np.array([math.cos(h), -math.sin(h), 0.0])
    u = np.cross(r, f)
    r2 = math.cos(b) * r - math.sin(b) * u
    return r2, np.cross(r2, f), f


def _pixel_rays(cam: Camera) -> np.ndarray:
    """(h, w, 3) unit directions through the pixel centres of a symmetric pinhole camera."""
    r, u, f = _basis(cam)
    t = math.tan(math.radians(cam.fov) / 2.0)
    j = (np.arange(cam.width) + 0.5) * 2.0 / cam.width - 1.0
    i = 1.0 - (np.arange(cam.height) + 0.5) * 2.0 / cam.height
    a, b = np.meshgrid(j * t, i * t * cam.height / cam.width)
    d = a[..., None] * r + b[..., None] * u + f
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _project(cam: Camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of world points in a symmetric pinhole camera (continuous; pixel centres at k + 0.5)."""
    r, u, f = _basis(cam)
    q = points - np.asarray(cam.position)
    x, y, z = q @ r, q @ u, q @ f
    t = math.tan(math.radians(cam.fov) / 2.0)
    col = (x / z / t + 1.0) * cam.width / 2.0
    row = (1.0 - y / z / (t * cam.height / cam.width)) * cam.height / 2.0
    return row, col


@pytest.fixture(scope="module")
def hf() -> Heightfield:
    return Heightfield(spectral_terrain(129, seed=5, height=700.0), spacing=30.0, origin=(100.0, -50.0))


def _low_cameras(hf: Heightfield) -> list[Camera]:
    x, y = 100.0 + 64 * 30.0, -50.0 + 20 * 30.0
    ground = float(hf.heights[20, 64])
    return [Camera((x, y, ground + 25.0), heading=20.0, pitch=-14.0, fov=60.0, width=64, height=40),
            Camera((x + 40.0, y + 25.0, ground + 40.0), heading=-70.0, pitch=-30.0, bank=8.0, fov=50.0,
                   width=48, height=48)]


def test_detail_off_renders_bit_identical_to_before():
    # the reference was rendered before sub-cell detail existed (commit ed2788e, as in test_drape)
    ref = np.load(os.path.join(DATA, "plain_reference.npz"))
    hf = Heightfield(ref["heights"], spacing=30.0, origin=(0.0, 0.0))
    cam = Camera((960.0, -300.0, 900.0), heading=5.0, pitch=-35.0, fov=70.0, width=64, height=48)
    for name, s in {"plain": BuiltinRenderer(),
                    "aa_water": BuiltinRenderer(samples=4, water_level=150.0, sun_elevation=12.0)}.items():
        for settings in (s, BuiltinRenderer(**{**s.__dict__, "detail": Detail(amplitude=0.0)})):
            p = render_heightfield(hf, cam, settings)
            for k in ("rgb", "alpha", "depth", "normal"):
                np.testing.assert_array_equal(p[k], ref[f"{name}_{k}"], err_msg=f"{name} {k}")


def test_hits_lie_on_the_displaced_surface_and_project_onto_their_pixels(hf):
    settings = BuiltinRenderer(detail=DETAIL, shadows=False)
    prep = prepare(hf)
    off_bilinear = 0
    for cam in _low_cameras(hf):
        p = render_heightfield(prep, cam, settings)
        P = RD._params(settings, hf, None, pixel_angle=2.0 * math.tan(math.radians(cam.fov) / 2.0) / cam.width)[0]
        depth = p["depth"].astype(np.float64)
        hits = np.asarray(cam.position) + np.where(np.isfinite(depth), depth, 0.0)[..., None] * _pixel_rays(cam)
        # the terrain, not the level surroundings beyond its edges
        x0, y0, x1, y1 = hf.extent
        ground = np.isfinite(depth) & (hits[..., 0] > x0) & (hits[..., 0] < x1) & (hits[..., 1] > y0) & (hits[..., 1] < y1)
        assert ground.mean() > 0.4
        rows, cols = _project(cam, hits[ground])
        ii, jj = np.nonzero(ground)
        assert np.abs(rows - (ii + 0.5)).max() < 0.01 and np.abs(cols - (jj + 0.5)).max() < 0.01
        pa = P[RD.L.PIX_ANGLE]
        for (i, j) in zip(ii[::3], jj[::3]):
            x, y, z = hits[i, j]
            surface = detail_height(prep.accel.heights, prep.normals, P, 100.0, -50.0, 30.0, x, y, depth[i, j] * pa)
            # depth is float32: its rounding moves the point by ~1e-7 of the distance
            assert abs(z - surface) < 2e-3 + 2e-6 * depth[i, j], (i, j, z, surface)
            bil = detail_height(prep.accel.heights, prep.normals, np.zeros(3), 100.0, -50.0, 30.0, x, y)
            off_bilinear += abs(z - bil) > 0.3
    assert off_bilinear > 200  # the detail really moved the surface


def test_the_hit_is_the_first_crossing_of_the_displaced_surface(hf):
    # a fine march along some rays finds no earlier crossing than the caster's hit
    settings = BuiltinRenderer(detail=DETAIL, shadows=False)
    prep = prepare(hf)
    cam = _low_cameras(hf)[0]
    p = render_heightfield(prep, cam, settings)
    P = RD._params(settings, hf, None, pixel_angle=2.0 * math.tan(math.radians(cam.fov) / 2.0) / cam.width)[0]
    pa = P[RD.L.PIX_ANGLE]
    dirs = _pixel_rays(cam)
    o = np.asarray(cam.position)
    for i, j in [(20, 5), (25, 30), (30, 60), (39, 12), (22, 47), (33, 33)]:
        t_hit = float(p["depth"][i, j])
        assert np.isfinite(t_hit)
        for s in np.linspace(0.5, t_hit - 0.05, 1500):
            x, y, z = o + s * dirs[i, j]
            assert z > detail_height(prep.accel.heights, prep.normals, P, 100.0, -50.0, 30.0, x, y, s * pa), (i, j, s)


_THREADS = """
import hashlib, json, sys
import numba
numba.set_num_threads(int(sys.argv[1]))
import numpy as np
sys.path.insert(0, sys.argv[2])
from conftest import spectral_terrain
from farm.renderers.builtin import BuiltinRenderer, render_heightfield
from farm.renderers.builtin.clouds import Clouds
from farm.renderers.builtin.detail import Detail
from projections.camera import Camera
from terrain.heightfield import Heightfield
hf = Heightfield(spectral_terrain(129, seed=5, height=700.0), spacing=30.0, origin=(100.0, -50.0))
cam = Camera((2020.0, 550.0, float(hf.heights[20, 64]) + 25.0), heading=20.0, pitch=-4.0, fov=60.0, width=64, height=40)
s = BuiltinRenderer(samples=4, detail=Detail(amplitude=4.0), clouds=Clouds(coverage=0.6, height=900.0, scale=700.0))
p = render_heightfield(hf, cam, s)
print(json.dumps({k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest() for k, v in p.items()}))
"""


def test_a_frame_is_identical_whatever_the_thread_count():
    out = []
    for n in (1, 2):
        run = subprocess.run([sys.executable, "-c", _THREADS, str(n), os.path.dirname(os.path.abspath(__file__))], capture_output=True, text=True,
                             timeout=900, cwd=ROOT)
        assert run.returncode == 0, run.stderr[-2000:]
        out.append(json.loads(run.stdout.strip().splitlines()[-1]))
    assert out[0] == out[1]


def test_detail_fades_with_distance(hf):
    prep = prepare(hf)
    far = Camera((100.0 + 64 * 30.0, -50.0 - 400.0, float(hf.heights.mean()) + 2000.0), heading=0.0, pitch=-60.0,
                 fov=60.0, width=96, height=96)
    near = _low_cameras(hf)[0]
    diff = {}
    for name, cam in (("far", far), ("near", near)):
        plain = render_heightfield(prep, cam, BuiltinRenderer())["rgb"]
        detailed = render_heightfield(prep, cam, BuiltinRenderer(detail=DETAIL))["rgb"]
        diff[name] = float(np.abs(detailed - plain).mean() / plain.mean())
    assert diff["far"] < 0.02, diff  # at 2000 m and 96 px the detail is below three pixels: faded out
    assert diff["near"] > 3 * diff["far"], diff
    # at 512 px the first octave is drawn at 2000 m: pixels change, the frame's mean brightness hardly
    sharp = far.replace(width=512, height=512)
    plain = render_heightfield(prep, sharp, BuiltinRenderer())["rgb"]
    detailed = render_heightfield(prep, sharp, BuiltinRenderer(detail=DETAIL))["rgb"]
    assert np.abs(detailed - plain).mean() > 1e-3 * plain.mean()
    assert abs(detailed.mean() - plain.mean()) < 0.005 * plain.mean()


def test_bad_detail_settings_are_named():
    problems = BuiltinRenderer(detail=Detail(octaves=0, roughness=1.5, amplitude=-1.0)).validate()
    names = {name for name, _ in problems}
    assert {"detail.octaves", "detail.roughness", "detail.amplitude"} <= names
