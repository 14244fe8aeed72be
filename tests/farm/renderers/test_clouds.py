"""The cloud deck (farm/renderers/builtin/clouds.py): nothing changes without it, its shadow falls along
the sun ray, and a script's CloudPos/CloudVel move it frame by frame as Terragen does."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from farm.renderers import RENDERERS, RenderRequest
from farm.renderers.builtin import BuiltinRenderer, render_heightfield
from farm.renderers.builtin import renderer as RD
from farm.renderers.builtin.accel import cloud_cover
from farm.renderers.builtin.clouds import Clouds
from jobs import parse_spec, plan
from projections.camera import Camera
from terrain.formats import write_heightfield
from terrain.heightfield import Heightfield

from .test_detail import _pixel_rays

DATA = os.path.join(os.path.dirname(__file__), "data")


def test_no_cover_renders_bit_identical_to_before():
    # the reference was rendered before clouds existed (commit ed2788e, as in test_drape)
    ref = np.load(os.path.join(DATA, "plain_reference.npz"))
    hf = Heightfield(ref["heights"], spacing=30.0, origin=(0.0, 0.0))
    cam = Camera((960.0, -300.0, 900.0), heading=5.0, pitch=-35.0, fov=70.0, width=64, height=48)
    for name, s in {"plain": BuiltinRenderer(),
                    "aa_water": BuiltinRenderer(samples=4, water_level=150.0, sun_elevation=12.0)}.items():
        settings = BuiltinRenderer(**{**s.__dict__, "clouds": Clouds(coverage=0.0, height=500.0)})
        p = render_heightfield(hf, cam, settings, clouds=(123.0, 456.0))
        for k in ("rgb", "alpha", "depth", "normal"):
            np.testing.assert_array_equal(p[k], ref[f"{name}_{k}"], err_msg=f"{name} {k}")


def test_the_decks_shadow_falls_where_the_sun_ray_through_it_meets_the_ground():
    # a level plane at 0 m seen from 300 m straight down, the deck at 800 m, the sun 40° high from 135°
    hf = Heightfield(np.zeros((129, 129), np.float32), spacing=20.0)
    cam = Camera((1280.0, 1280.0, 300.0), heading=0.0, pitch=-90.0, fov=90.0, width=80, height=80)
    deck = Clouds(coverage=0.5, height=800.0, density=10.0, scale=150.0, softness=0.05)
    base = dict(sun_heading=135.0, sun_elevation=40.0, haze_distance=None, adaptive=False)
    shaded = render_heightfield(hf, cam, BuiltinRenderer(clouds=deck, **base), clouds=(30.0, -70.0))["rgb"]
    clear = render_heightfield(hf, cam, BuiltinRenderer(**base))["rgb"]
    dark = render_heightfield(hf, cam, BuiltinRenderer(**{**base, "sun_intensity": 0.0}))["rgb"]
    P = RD._params(BuiltinRenderer(clouds=deck, **base), hf, None, clouds=(30.0, -70.0))[0]
    # the sun ray from each pixel's ground point, written out here: toward heading 135°, 40° up
    h, e = math.radians(135.0), math.radians(40.0)
    sun = np.array([math.sin(h) * math.cos(e), math.cos(h) * math.cos(e), math.sin(e)])
    d = _pixel_rays(cam)
    ground = np.asarray(cam.position) + (300.0 / -d[..., 2])[..., None] * d
    at_deck = ground + (800.0 / sun[2]) * sun
    q = np.array([[cloud_cover(P, x, y) for x, y in row] for row in at_deck[..., :2]])
    opaque, clear_sky = q > 0.999, q == 0.0
    assert opaque.mean() > 0.1 and clear_sky.mean() > 0.1
    np.testing.assert_array_equal(shaded[clear_sky], clear[clear_sky])  # sunlit as without clouds
    np.testing.assert_allclose(shaded[opaque], dark[opaque], rtol=2e-3, atol=1e-6)  # only the sky's light
    # the shadow is where the sun projection says, not straight below the clouds
    below = np.array([[cloud_cover(P, x, y) for x, y in row] for row in ground[..., :2]]) > 0.999
    assert (below & clear_sky).mean() > 0.05


def _script(tmp_path, text: str) -> str:
    path = tmp_path / "clouds.tgs"
    path.write_bytes(text.replace("\n", "\r\n").encode())
    return str(path)


def _spec(tmp_path, tgs_path: str, tweens: int):
    text = f"""\
name: clouds
output: out
terrain: {{fbm: {{size: 33, cell: 30, height: 50, seed: 2}}}}
camera: {{tgs: {tgs_path}, tweens: {tweens}, interpolation: linear}}
view: {{mono: {{width: 40, height: 40}}}}
render: {{engine: builtin, clouds: {{coverage: 0.5, height: 3000, scale: 900}}}}
"""
    return parse_spec(text, str(tmp_path / "job.yaml"), RENDERERS)


SCRIPT = """; clouds drift east at 2 terrain units per frame from (10, 20)
InitAnim "C:\\frames\\clouds", 1
CloudPos 10, 20
CloudVel 2, 90
CamPos 16, 16, 20
CamH 0
CamP 90
Zoom 1
FRend
FRend
FRend
"""


@pytest.mark.parametrize("tweens", [0, 1])
def test_cloudpos_and_cloudvel_of_a_script_move_the_deck(tmp_path, tweens):
    s = _spec(tmp_path, _script(tmp_path, SCRIPT), tweens)
    offsets = {t.frame: t.params["clouds"] for t in plan(s) if t.kind == "render"}
    assert sorted(offsets) == list(range(1, 4 + 2 * tweens))
    for frame, off in offsets.items():
        n = 1 + (frame - 1) / (tweens + 1)  # the script's own frame: CloudPos at frame 0, CloudVel per frame
        assert off == pytest.approx(((10 + 2 * n) * 30.0, 20 * 30.0), abs=1e-9)


def test_the_moved_deck_is_rendered_where_the_script_puts_it(tmp_path):
    s = _spec(tmp_path, _script(tmp_path, SCRIPT), 0)
    tasks = {t.frame: t for t in plan(s) if t.kind == "render"}
    hf = Heightfield(np.zeros((33, 33), np.float32), spacing=30.0)
    terrain = str(tmp_path / "flat.exr")
    write_heightfield(terrain, hf)
    renderer = s.render.renderer
    images = {}
    for frame in (1, 3):
        t = tasks[frame]
        cam = t.params["camera"].replace(width=40, height=40)
        req = RenderRequest(terrain, cam, frame, "main", str(tmp_path / f"f{frame}.exr"), clouds=t.params["clouds"])
        images[frame] = renderer.render_layers(req)["rgb"]
    assert np.abs(images[3] - images[1]).mean() > 1e-3  # the deck moved
    # frame 3's deck seen from a camera moved with it (2 frames × 2 units × 30 m east) is frame 1's image
    cam1 = tasks[1].params["camera"].replace(width=40, height=40)
    x, y, z = cam1.position
    moved = render_heightfield(hf, cam1.replace(position=(x + 120.0, y, z)), renderer, clouds=tasks[3].params["clouds"])
    np.testing.assert_allclose(moved["rgb"], images[1], rtol=1e-5, atol=1e-6)


def test_a_script_that_holds_its_clouds_still_keeps_the_deck_in_place(tmp_path):
    # the castle-game skybox script: CloudPos 0 0, CloudVel 0 0 ("so that clouds will not move")
    real = os.path.join(os.path.dirname(__file__), "..", "..", "tgs", "data",
                        "castle-game_sunset_background_render_script.tgs")
    s = _spec(tmp_path, os.path.abspath(real), 0)
    offsets = {t.frame: t.params["clouds"] for t in plan(s) if t.kind == "render"}
    assert len(offsets) == 6 and set(offsets.values()) == {(0.0, 0.0)}


def test_bad_cloud_settings_are_named():
    names = {n for n, _ in BuiltinRenderer(clouds=Clouds(coverage=2.0, octaves=0, position=(1.0,))).validate()}
    assert {"clouds.coverage", "clouds.octaves", "clouds.position"} <= names
