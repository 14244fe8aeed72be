"""The assemble task on real files: faces → dome/panorama, wide eyes → pair, checks before writing."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from farm.errors import TaskInputError
from farm.worker import run_task
from farm.tasks.assemble import run_assemble
from jobs.graph import Task
from projections import (
    Assembly, Camera, EquirectRig, FisheyeRig, StereoRig, cube_to_equirect, cube_to_fisheye, read_image, write_image,
)


def _faces(tmp_path, letters, n=16, seed=0, channels=3, prefix="views/f.0003"):
    rng = np.random.default_rng(seed)
    data, rel = {}, []
    for f in letters:
        a = rng.random((n, n, channels), dtype=np.float32) * 4 - 1  # beyond [0, 1]: must survive
        path = f"{prefix}.{f}.exr"
        write_image(tmp_path / path, a)
        data[f] = a
        rel.append(path)
    return data, tuple(rel)


def _task(assembly, inputs, outputs, views=None, keep=None):
    params = {"assembly": assembly}
    if views is not None:
        params["views"] = views
    if keep is not None:
        params["keep_inputs"] = keep
    return Task(id="assemble.0003", kind="assemble", frame=3, params=params, inputs=inputs, outputs=outputs)


def test_fisheye_task_as_the_planner_builds_it(tmp_path):
    rig = FisheyeRig(size=40, aperture=180.0, tilt=20.0, face_size=16)
    views = tuple(v.name for v in rig.views(Camera()))
    data, rel = _faces(tmp_path, views)
    task = _task(rig.assembly(), rel, ("dome.0003.exr",), views, keep=rig.assembly()["keep_faces"])
    meta = run_task(task, str(tmp_path))["meta"]  # the worker's path: assemble, verify, then delete the faces
    assert meta["size"] == [40, 40] and meta["deleted"] == 5
    img = read_image(tmp_path / "dome.0003.exr")
    assert img.channels == ("R", "G", "B", "A")
    np.testing.assert_array_equal(img.pixels, cube_to_fisheye(data, 40, 180.0, 20.0))
    assert not any((tmp_path / r).exists() for r in rel)  # keep_faces false: gone after the dome is written
    assert img.pixels.min() < 0 and img.pixels.max() > 1


def test_equirect_keeps_faces_and_is_opaque(tmp_path):
    data, rel = _faces(tmp_path, "frbltd", channels=4)  # a renderer's A: its terrain coverage
    a = EquirectRig(width=48, face_size=16, keep_faces=True).assembly()
    run_assemble(_task(a, rel, ("plain.exr",)), str(tmp_path))  # views default to the assembly's faces
    assert read_image(tmp_path / "plain.exr").channels == ("R", "G", "B")  # no passes given: the colour
    run_assemble(_with_passes(_task(a, rel, ("pano.exr",)), ["rgb", "alpha"]), str(tmp_path))  # as a job plans it
    img = read_image(tmp_path / "pano.exr")
    assert img.channels == ("R", "G", "B", "A") and img.pixels.shape == (24, 48, 4)
    truth = cube_to_equirect(data, 48)
    np.testing.assert_array_equal(img.pixels[..., :3], truth[..., :3])
    assert np.all(img.pixels[..., 3] == 1.0)  # a panorama fills its whole frame
    assert all((tmp_path / r).exists() for r in rel)
    run_assemble(_with_passes(_task(a, rel, ("pano2.exr",)), ["rgb", "coverage"]), str(tmp_path))
    img = read_image(tmp_path / "pano2.exr")
    assert img.channels == ("R", "G", "B", "coverage")
    np.testing.assert_array_equal(img.pixels[..., :3], truth[..., :3])
    np.testing.assert_array_equal(img.channel("coverage"), np.clip(truth[..., 3], 0, 1))  # the terrain matte


def _with_passes(task, passes):
    return dataclasses.replace(task, params={**task.params, "passes": tuple(passes)})


def _render_like_faces(tmp_path, letters, n=16):
    """Faces as the builtin renderer writes them: R G B A(coverage) Z N.X N.Y N.Z; sky in the top half."""
    rel, data = [], {}
    rng = np.random.default_rng(5)
    for f in letters:
        px = np.zeros((n, n, 8), np.float32)
        px[..., :3] = rng.random((n, n, 3)) * 0.8
        px[n // 2:, :, 3] = 1.0  # terrain below, sky above: a terrain matte that is not the dome's circle
        px[..., 4] = np.where(px[..., 3] > 0, 100.0 + rng.random((n, n)), np.inf)
        px[..., 5:8] = (0.0, 0.0, 1.0)
        path = f"views/d.{f}.exr"
        write_image(tmp_path / path, px, ("R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z"))
        rel.append(path)
        data[f] = px
    return data, tuple(rel)


def test_dome_alpha_is_the_circle_not_the_terrain_matte(tmp_path):
    rig = FisheyeRig(size=40, face_size=16, keep_faces=True, supersample=2)
    a = rig.assembly()
    data, rel = _render_like_faces(tmp_path, a["faces"])
    run_assemble(_with_passes(_task(a, rel, ("dome.exr",)), ["rgb", "alpha", "coverage", "depth"]), str(tmp_path))
    img = read_image(tmp_path / "dome.exr")
    assert img.channels == ("R", "G", "B", "A", "Z", "coverage")
    rgb_only = {f: d[..., :3] for f, d in data.items()}
    circle = cube_to_fisheye(rgb_only, 40, supersample=2)[..., 3]  # the coverage of the dome's circle alone
    np.testing.assert_array_equal(img.channel("A"), circle)
    matte = cube_to_fisheye({f: d[..., 3:4] for f, d in data.items()}, 40, supersample=2, alpha=None)[..., 0]
    np.testing.assert_array_equal(img.channel("coverage"), matte)
    assert 0 < (img.channel("A") > 0.5).sum() and (matte < img.channel("A")).any()  # two different mattes


@pytest.mark.parametrize("ext,bits,mode", [(".png", 8, "RGBA"), (".tif", 16, "RGBA")])
def test_master_from_render_views_is_rgba_in_the_formats_layout(tmp_path, ext, bits, mode):
    from PIL import Image as PILImage

    from projections import image_format

    a = FisheyeRig(size=32, face_size=16, keep_faces=True).assembly()
    _, rel = _render_like_faces(tmp_path, a["faces"])
    run_assemble(_task(a, rel, ("dome" + ext,)), str(tmp_path))  # 8-channel views: failed with "8-channel" before
    path = tmp_path / ("dome" + ext)
    assert image_format(path) == f"uint{bits}"
    with PILImage.open(path) as im:
        im.load()
        assert im.mode == mode and im.size == (32, 32)
        if ext == ".tif":
            assert tuple(im.tag_v2[258]) == (16, 16, 16, 16) and im.tag_v2[338] in (2, (2,))  # straight alpha
        alpha = np.asarray(im)[..., 3]
    assert alpha[0, 0] == 0 and alpha[16, 16] == 255


def test_png_dome_rim_has_straight_alpha(tmp_path):
    faces = {f: np.full((8, 8, 3), 0.2, np.float32) for f in "frblt"}
    rel = []
    for f, px in faces.items():
        write_image(tmp_path / f"{f}.exr", px)
        rel.append(f"{f}.exr")
    a = Assembly.make("fisheye", size=32, supersample=4, faces=tuple("frblt"))
    run_assemble(_task(a, tuple(rel), ("d.png",)), str(tmp_path))
    px = read_image(tmp_path / "d.png").pixels
    rim = (px[..., 3] > 0.1) & (px[..., 3] < 0.9)
    assert rim.sum() > 8
    # the colour of the part inside the circle, not darkened by the alpha a second time
    expect = round((1.055 * 0.2 ** (1 / 2.4) - 0.055) * 255) / 255
    np.testing.assert_allclose(px[rim][:, :3], expect, atol=1.5 / 255)


def test_a_pass_the_views_lack_names_the_view(tmp_path):
    _, rel = _faces(tmp_path, "frblt")  # R G B only
    a = FisheyeRig(size=32, face_size=16).assembly()
    with pytest.raises(TaskInputError, match=r"f\.0003\.f\.exr: view 'f' has no depth pass"):
        run_assemble(_with_passes(_task(a, rel, ("dome.exr",), a["faces"]), ["rgb", "depth"]), str(tmp_path))
    assert not (tmp_path / "dome.exr").exists()


def test_png_output_is_srgb_encoded(tmp_path):
    faces = {f: np.full((8, 8, 3), 0.2, np.float32) for f in "frbltd"}
    rel = []
    for f, a in faces.items():
        write_image(tmp_path / f"{f}.exr", a)
        rel.append(f"{f}.exr")
    run_assemble(_task(Assembly.make("equirect", width=16, faces=tuple("frbltd")), tuple(rel), ("p.png",)), str(tmp_path))
    px = read_image(tmp_path / "p.png").pixels
    assert px[0, 0, 0] == pytest.approx(round((1.055 * 0.2 ** (1 / 2.4) - 0.055) * 255) / 255)


def test_mis_sized_face_names_the_file_and_writes_nothing(tmp_path):
    _, rel = _faces(tmp_path, "frblt")
    write_image(tmp_path / rel[2], np.zeros((8, 8, 3), np.float32))
    a = FisheyeRig(size=32, face_size=16).assembly()
    with pytest.raises(TaskInputError, match=r"f\.0003\.b\.exr.*8x8, expected 16x16") as info:
        run_assemble(_task(a, rel, ("dome.exr",), a["faces"]), str(tmp_path))
    assert info.value.path.endswith("views/f.0003.b.exr") and info.value.retryable is False
    assert not (tmp_path / "dome.exr").exists()
    assert all((tmp_path / r).exists() for r in rel)


def test_missing_face_names_the_file(tmp_path):
    _, rel = _faces(tmp_path, "frblt")
    os.unlink(tmp_path / rel[4])
    a = FisheyeRig(size=32, face_size=16).assembly()
    with pytest.raises(TaskInputError, match=r"f\.0003\.t\.exr: view 't' is missing"):
        run_assemble(_task(a, rel, ("dome.exr",)), str(tmp_path))
    assert not (tmp_path / "dome.exr").exists()


def test_wider_dome_than_the_faces_cover(tmp_path):
    _, rel = _faces(tmp_path, "frblt")
    a = Assembly.make("fisheye", size=32, aperture=300.0, tilt=0.0, faces=tuple("frblt"))
    with pytest.raises(TaskInputError, match="needs cube face 'd'"):
        run_assemble(_task(a, rel, ("dome.exr",)), str(tmp_path))


def test_stereo_crop_task(tmp_path):
    rig = StereoRig(width=30, height=10, eye_separation=0.5, zero_parallax=3.0, method="crop", fov=60.0)
    left_view, right_view = rig.views(Camera())
    d = left_view.crop[0]
    w = 30 + d
    assert left_view.camera.width == w and d > 0
    rng = np.random.default_rng(2)
    left, right = rng.random((10, w, 3), dtype=np.float32), rng.random((10, w, 3), dtype=np.float32)
    write_image(tmp_path / "views/s.L.exr", left)
    write_image(tmp_path / "views/s.R.exr", right)
    task = _task(rig.assembly(), ("views/s.L.exr", "views/s.R.exr"), ("s.L.exr", "s.R.exr"), ("L", "R"), keep=False)
    meta = run_task(_with_passes(task, ["rgb", "alpha"]), str(tmp_path))["meta"]
    assert meta["size"] == [30, 10] and meta["deleted"] == 2
    eyes = read_image(tmp_path / "s.L.exr"), read_image(tmp_path / "s.R.exr")
    assert [e.channels for e in eyes] == [("R", "G", "B", "A")] * 2
    np.testing.assert_array_equal(eyes[0].pixels[..., :3], left[:, d:])
    np.testing.assert_array_equal(eyes[1].pixels[..., :3], right[:, :30])
    assert all(np.all(e.channel("A") == 1.0) for e in eyes)  # an eye fills its frame


def test_stereo_eyes_of_different_sizes(tmp_path):
    write_image(tmp_path / "L.exr", np.zeros((10, 34, 3), np.float32))
    write_image(tmp_path / "R.exr", np.zeros((10, 33, 3), np.float32))
    a = Assembly.make("stereo_crop", width=30, height=10)
    with pytest.raises(TaskInputError, match=r"R\.exr: right eye is 33x10"):
        run_assemble(_task(a, ("L.exr", "R.exr"), ("a.exr", "b.exr")), str(tmp_path))
    assert not (tmp_path / "a.exr").exists()


def test_half_float_views_give_a_half_float_result(tmp_path):
    from projections import image_format

    rel = []
    for f in "frblt":
        write_image(tmp_path / f"{f}.exr", np.full((8, 8, 3), 0.3, np.float32), half=True)
        rel.append(f"{f}.exr")
    a = FisheyeRig(size=16, face_size=8, keep_faces=True).assembly()
    run_assemble(_task(a, tuple(rel), ("d.exr", )), str(tmp_path))
    assert image_format(tmp_path / "d.exr") == "half"
    write_image(tmp_path / "f.exr", np.full((8, 8, 3), 0.3, np.float32))  # one full-float face: float out
    run_assemble(_task(a, tuple(rel), ("e.exr", )), str(tmp_path))
    assert image_format(tmp_path / "e.exr") == "float"


@pytest.mark.parametrize("name,pixels,kw,problem", [
    ("eight.tif", np.random.default_rng(1).random((4, 4, 8), dtype=np.float32), {}, "a tif frame is RGB or RGBA"),
    ("float.tif", np.random.default_rng(1).random((4, 4, 3), dtype=np.float32), {}, "stores float pixels"),
    ("wide.png", np.random.default_rng(1).random((4, 4, 3), dtype=np.float32), {"bits": 16}, "a png frame is 8-bit"),
    ("good.tif", np.random.default_rng(1).random((4, 4, 4), dtype=np.float32), {"bits": 16}, None),
    ("good.png", np.random.default_rng(1).random((4, 4, 3), dtype=np.float32), {}, None),
])
def test_output_check_holds_png_and_tiff_to_their_normal_layout(tmp_path, name, pixels, kw, problem):
    from farm.verify import check_output

    write_image(tmp_path / name, pixels, **kw)
    got = check_output(str(tmp_path / name))
    assert (got is None) if problem is None else (problem in got)


@dataclasses.dataclass(frozen=True)
class _FileOnlyRenderer:
    """A renderer that only writes files (as Terragen does): a colour ramp, RGB, linear EXR."""

    def render(self, request) -> None:
        cam = request.camera
        ramp = np.linspace(0.0, 1.0, cam.width, dtype=np.float32)
        px = np.repeat(np.repeat(ramp[None, :, None], cam.height, 0), 3, 2)
        write_image(request.output, px, ("R", "G", "B"))


def test_render_task_writes_a_file_only_renderers_frame_with_the_chosen_passes(tmp_path):
    from farm.tasks.render import run_render
    from projections.imageio import linear_to_srgb

    (tmp_path / "t.exr").write_bytes(b"")  # the renderer reads no terrain
    cam = Camera(width=12, height=4)
    task = Task(id="render.0000.main", kind="render", frame=0, inputs=("t.exr",), outputs=("x.0000.png",),
                params={"renderer": _FileOnlyRenderer(), "camera": cam, "view": "main", "passes": ("rgb", "alpha")})
    run_render(task, str(tmp_path))
    img = read_image(tmp_path / "x.0000.png")
    assert img.channels == ("R", "G", "B", "A") and img.pixels.shape == (4, 12, 4)
    expect = np.round(linear_to_srgb(np.linspace(0.0, 1.0, 12)) * 255) / 255
    np.testing.assert_allclose(img.pixels[0, :, 0], expect, atol=0.5 / 255)  # sRGB once, from linear
    assert np.all(img.channel("A") == 1.0)
    assert not os.listdir(tmp_path / "views")  # the renderer's own file is gone
    with pytest.raises(TaskInputError, match="no coverage to write"):
        run_render(_with_passes(task, ["rgb", "coverage"]), str(tmp_path))


@pytest.mark.parametrize("name,channels", [("d.png", ("R", "G", "B", "A")), ("d.jpg", ("R", "G", "B")),
                                           ("d.exr", ("R", "G", "B", "A"))])
def test_without_passes_a_dome_gets_its_circle_where_the_format_holds_one(tmp_path, name, channels):
    _, rel = _faces(tmp_path, "frblt")  # farm stitch's tasks give no passes
    a = FisheyeRig(size=32, face_size=16, keep_faces=True).assembly()
    run_assemble(_task(a, rel, (name,), a["faces"]), str(tmp_path))
    assert read_image(tmp_path / name).channels == channels
    with pytest.raises(TaskInputError, match=r"a frame is written as .*not \.xyz"):
        run_assemble(_task(a, rel, ("d.xyz",), a["faces"]), str(tmp_path))
