"""The built-in renderer's per-pixel ray loop (farm/renderers/builtin/rays.py) and the ODS rigs through ``farm run``.

The loop's rays are compared with projections.rays' numpy generator (which
tests/projections/test_ods_rays.py checks against hand geometry); the rendered
depth against the analytic intersection with a level plane; IPD 0 against the
mono images; and jobs with each rig run for real.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from farm import load_spec
from farm.errors import TaskInputError
from farm.renderers import BuiltinRenderer, render_heightfield
from farm.renderers.builtin.rays import world_ray_field
from farm.renderers.terragen import TerragenRenderer
from farm.tasks.render import run_render
from jobs import plan
from jobs.graph import Task
from projections import read_image
from projections.camera import Camera
from projections.rays import RayCamera, RayImage
from projections.slit import assemble_slits, slit_tiles, tile_camera
from projections.rigs import face_camera
from projections.stitch import cube_to_fisheye
from terrain.heightfield import Heightfield

FAST = BuiltinRenderer(shadows=False, haze_distance=None)

IMAGES = [
    RayImage("equirect", 64, 64, eye="top_bottom", ipd=3.0, zero_parallax=20.0),
    RayImage("equirect", 64, 32, eye="side_by_side", ipd=3.0, falloff=None),
    RayImage("fisheye", 32, 32, eye="L", ipd=3.0, tilt=30.0, zero_parallax=5.0, aperture=200.0),
    RayImage("fisheye", 32, 32, eye="R", ipd=3.0, falloff=-10.0),
    RayImage("pinhole", 40, 30, eye="R", fov=70.0, shift=(0.1, -0.05), ipd=1.0),
    RayImage("equirect", 16, 8),
]


def ray_camera(img: RayImage, pos=(10.0, 20.0, 30.0), **angles) -> RayCamera:
    return RayCamera(position=pos, width=img.width, height=img.height, rays=img, **angles)


@pytest.mark.parametrize("img", IMAGES, ids=lambda i: f"{i.lens}-{i.eye}")
def test_the_loop_traces_the_generators_rays(img):
    cam = ray_camera(img, heading=33.0, pitch=-10.0, bank=5.0)
    rng = np.random.default_rng(0)
    rows, cols = rng.uniform(0, img.height, 400), rng.uniform(0, img.width, 400)
    want = cam.world_rays(rows, cols)
    got = world_ray_field(cam, rows, cols)
    assert np.array_equal(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1], atol=1e-12)
    np.testing.assert_allclose(got[2], want[2], atol=1e-12)


def level_ground(n=33, spacing=10.0) -> Heightfield:
    return Heightfield(np.zeros((n, n), np.float32), spacing=spacing)  # with the level surroundings: the plane z = 0


@pytest.mark.parametrize("img", IMAGES[:4], ids=lambda i: f"{i.lens}-{i.eye}")
def test_depth_is_the_distance_to_the_plane_along_each_pixels_own_ray(img):
    cam = ray_camera(img, pos=(160.0, 160.0, 40.0), heading=20.0)
    passes = render_heightfield(level_ground(), cam, FAST)
    inside, o, d = cam.world_rays()
    down = inside & (d[..., 2] < -0.05)
    t = -o[..., 2] / np.where(down, d[..., 2], -1.0)
    np.testing.assert_allclose(passes["depth"][down], t[down], rtol=2e-5)
    assert np.isinf(passes["depth"][inside & (d[..., 2] > 0.05)]).all()  # sky
    if img.lens == "fisheye":  # outside the circle: nothing, and the matte says so
        assert not passes["rgb"][~inside].any() and not passes["inside"][~inside].any()
        assert (passes["inside"][inside] > 0).all()
    else:
        assert (passes["inside"] == 1).all()


def test_zero_ipd_renders_the_mono_images(rough_hf):
    pos = (1900.0, 1800.0, 950.0)
    s = BuiltinRenderer(samples=4, water_level=150.0)
    mono = render_heightfield(rough_hf, ray_camera(RayImage("fisheye", 96, 96, tilt=40.0), pos, heading=30.0), s)
    for eye in ("L", "R"):
        img = RayImage("fisheye", 96, 96, eye=eye, tilt=40.0, ipd=0.0, zero_parallax=50.0)
        got = render_heightfield(rough_hf, ray_camera(img, pos, heading=30.0), s)
        for name in ("rgb", "alpha", "depth", "inside"):
            assert np.array_equal(got[name], mono[name])
    # and the mono ray image is the cube-faces dome master (a resampling of the same scene) to a small difference
    cam = ray_camera(RayImage("fisheye", 96, 96, tilt=40.0), pos, heading=30.0)
    faces = {f: render_heightfield(rough_hf, face_camera(cam, f, 128), s)["rgb"] for f in "frbltd"}
    cube = cube_to_fisheye(faces, 96, 180.0, 40.0, supersample=2)
    inner = np.hypot(*np.meshgrid(np.arange(96) - 47.5, np.arange(96) - 47.5)) < 44
    diff = np.abs(cube[..., :3] - mono["rgb"])[inner]
    assert diff.mean() < 0.01 * mono["rgb"][inner].mean() + 1e-3


def test_a_still_image_does_not_depend_on_the_thread_count(rough_hf):
    import numba

    img = RayImage("equirect", 96, 96, eye="top_bottom", ipd=40.0, zero_parallax=800.0)
    cam = ray_camera(img, (1900.0, 1800.0, 950.0), heading=30.0)
    s = BuiltinRenderer(samples=4)
    a = render_heightfield(rough_hf, cam, s)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        b = render_heightfield(rough_hf, cam, s)
    finally:
        numba.set_num_threads(before)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_a_pinhole_only_renderer_refuses_per_pixel_rays(tmp_path):
    cam = ray_camera(RayImage("fisheye", 8, 8, eye="L", ipd=1.0))
    task = Task(id="render.0000.L", kind="render", frame=0,
                params={"renderer": TerragenRenderer(), "engine": "terragen", "camera": cam, "view": "L"},
                inputs=(str(tmp_path / "t.exr"),), outputs=("o.png",))
    with pytest.raises(TaskInputError, match="method: slit"):
        run_render(task, str(tmp_path))


def test_assembled_tiles_match_the_direct_render(rough_hf):
    # the slit route's tiles are ordinary pinhole renders; joined, they are the per-pixel-ray image
    s = BuiltinRenderer(shadows=False, haze_distance=None)
    img = RayImage("equirect", 128, 128, eye="top_bottom", ipd=60.0, zero_parallax=1500.0)
    cam = Camera((1900.0, 1800.0, 950.0), heading=30.0)
    direct = render_heightfield(rough_hf, RayCamera(position=cam.position, heading=30.0, width=128, height=128, rays=img), s)
    tiles = {}
    for t in slit_tiles(img, 32, 2):
        p = render_heightfield(rough_hf, tile_camera(cam, t), s)
        tiles[t.name] = np.concatenate([p["rgb"], p["depth"][..., None]], axis=-1)
    out, inside = assemble_slits(img, 32, 2, tiles)
    assert (inside == 1).all()
    ground_px = np.isfinite(direct["depth"]) & np.isfinite(out[..., 3])
    assert ground_px.mean() > 0.3 and (np.isfinite(direct["depth"]) == np.isfinite(out[..., 3])).mean() > 0.99
    rel = np.abs(out[..., 3][ground_px] - direct["depth"][ground_px]) / direct["depth"][ground_px]
    assert np.median(rel) < 2e-3
    assert np.abs(out[..., :3] - direct["rgb"]).mean() < 0.03 * direct["rgb"].mean()


SPEC = """\
name: {name}
output: out
frames: 0-1
terrain:
  fbm: {{seed: 3, size: 65, cell: 30, height: 600}}
camera:
  keyframes:
    - {{frame: 0, position: [900, 700, 1100], heading: 40, pitch: 0, fov: 70}}
    - {{frame: 1, position: [960, 700, 1100], heading: 40, pitch: 0, fov: 70}}
view:
  {view}
render:
  engine: builtin
  format: png
  passes: [rgb, alpha]
  samples: 2
cluster:
  local: {{workers: 1, threads: 2}}
"""

JOBS = {
    "ods": ("ods: {width: 64, ipd: 40, zero_parallax: 1500}", ("",), (64, 64)),
    "ods_sbs": ("ods: {width: 64, layout: side_by_side, ipd: 40}", ("",), (32, 128)),
    "ods_fisheye": ("ods_fisheye: {size: 48, ipd: 40, tilt: 30, zero_parallax: 1500}", (".L", ".R"), (48, 48)),
}


@pytest.mark.parametrize("name", sorted(JOBS))
def test_farm_run_renders_the_ods_rig(tmp_path, name):
    view, suffixes, shape = JOBS[name]
    path = tmp_path / "job.yaml"
    path.write_text(SPEC.format(name=name, view=view))
    spec = load_spec(path)
    graph = plan(spec)
    renders = [t for t in graph.tasks if t.kind == "render"]
    assert not [t for t in graph.tasks if t.kind == "assemble"] and len(renders) == 2 * len(suffixes)
    run = subprocess.run([sys.executable, "-m", "farm.cli", "run", str(path)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    for frame in (0, 1):
        images = [read_image(os.path.join(spec.output, f"{name}.{frame:04d}{s}.png")) for s in suffixes]
        for image in images:
            assert image.pixels.shape[:2] == shape and image.channels == ("R", "G", "B", "A")
            rgb, alpha = image.pixels[..., :3], image.channel("A")
            if name == "ods_fisheye":
                assert alpha[0, 0] == 0 and alpha[24, 24] == 1 and not rgb[alpha == 0].any()
            else:
                assert (alpha == 1).all()
            assert rgb[alpha == 1].max() > rgb[alpha == 1].min()
        eyes = ([images[0].pixels[:32], images[0].pixels[32:]] if name == "ods" else
                [images[0].pixels[:, :64], images[0].pixels[:, 64:]] if name == "ods_sbs" else
                [im.pixels for im in images])
        assert np.abs(eyes[0] - eyes[1]).max() > 0  # two eyes, not one image twice


@pytest.mark.slow  # two farm runs; test_assembled_tiles_match_the_direct_render checks the route in-process
def test_farm_run_slit_route_matches_the_direct_route(tmp_path):
    out = {}
    for method in ("direct", "slit"):
        d = tmp_path / method
        d.mkdir()
        view = f"ods: {{width: 64, ipd: 40, zero_parallax: 1500, method: {method}, strips: 16, bands: 2}}"
        (d / "job.yaml").write_text(SPEC.format(name="pano", view=view).replace("frames: 0-1", "frames: 0")
                                    .replace("format: png", "format: exr").replace("samples: 2", "samples: 1"))
        graph = plan(load_spec(d / "job.yaml"))
        kinds = sorted({t.kind for t in graph.tasks})
        assert kinds == (["render", "terrain"] if method == "direct" else ["assemble", "render", "terrain"])
        run = subprocess.run([sys.executable, "-m", "farm.cli", "run", "job.yaml"], capture_output=True, text=True,
                             cwd=d, timeout=600)
        assert run.returncode == 0, run.stdout + run.stderr
        out[method] = read_image(str(d / "out" / "pano.0000.exr")).pixels
        if method == "slit":
            assert not os.listdir(d / "out" / "views")  # the tiles go once the panorama is written
    assert out["slit"].shape == out["direct"].shape == (64, 64, 4)
    diff = np.abs(out["slit"][..., :3] - out["direct"][..., :3])
    assert diff.mean() < 0.05 * out["direct"][..., :3].mean()


@pytest.mark.parametrize("name, view, files", [
    ("ods_dome", {"size": 64}, ("ods_dome.0000.L.png", "ods_dome.0000.R.png", "ods_dome.0001.R.png")),
    ("ods_panorama", {"width": 64}, ("ods_panorama.0000.png", "ods_panorama.0001.png")),
])
def test_the_examples_run_reduced(tmp_path, name, view, files):
    """examples/ods_dome.yaml and ods_panorama.yaml as docs/projections.md shows them, two frames at tiny sizes."""
    import shutil

    import yaml

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    shutil.copytree(os.path.join(root, "examples"), tmp_path / "examples")
    path = tmp_path / "examples" / f"{name}.yaml"
    data = yaml.safe_load(path.read_text())
    (kind, settings), = data["view"].items()
    data["view"] = {kind: {**settings, **view}}
    data["frames"] = "0-1"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    run = subprocess.run([sys.executable, "-m", "farm.cli", "run", f"examples/{name}.yaml"], capture_output=True,
                         text=True, cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    for f in files:
        img = read_image(str(tmp_path / "renders" / name / f))
        assert img.pixels[..., :3].max() > img.pixels[..., :3].min()
