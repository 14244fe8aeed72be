"""Sketch-to-terrain: silhouettes that match the strokes, footprints, separable edits, rivers, noise, files."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from projections.camera import Camera
from terrain import Heightfield, TerrainError
from terrain.sketch import (Sketch, SketchError, Stroke, add_noise, ground_points, load_strokes,
                            neighbour_average, parse_path_data, parse_strokes_yaml, parse_svg, pixel_rays,
                            resample_polyline, silhouette, sketch_terrain)
from terrain.sketch.mountains import _bilinear

CAM = Camera(position=(1280.0, -300.0, 80.0), heading=0.0, pitch=-3.0, fov=60.0, width=320, height=180)


def gentle_base(n=257, spacing=10.0):
    y, x = np.mgrid[0:n, 0:n].astype(float)
    h = 6.0 * np.sin(x / 11.0) * np.cos(y / 13.0) + 0.02 * y  # a few metres of relief
    return Heightfield(h.astype(np.float32), spacing=spacing)


def distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((points[:, None] - a[None]) * ab[None]).sum(-1) / (ab ** 2).sum(-1)[None], 0, 1)
    return np.linalg.norm(points[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1).min(1)


STROKES = {
    "mountain": Stroke("mountain", ((70, 120), (110, 70), (160, 40), (200, 75), (240, 120))),
    "round": Stroke("mountain", tuple((160 + 60 * np.cos(t), 120 - 70 * np.sin(t))
                                      for t in np.linspace(np.pi, 0, 40))),
    "range": Stroke("mountain", ((60, 120), (100, 50), (140, 85), (190, 30), (250, 120))),
    "bump": Stroke("mountain", ((60, 120), (120, 80), (250, 60))),
}
KINDS = {"mountain": "mountain", "round": "mountain", "range": "range", "bump": "bump"}


@pytest.fixture(scope="module")
def base():
    return gentle_base()


@pytest.fixture(scope="module")
def base_silhouette(base):
    return silhouette(base, CAM)


@pytest.mark.parametrize("name", list(STROKES))
def test_the_silhouette_from_the_sketch_camera_follows_the_stroke(name, base, base_silhouette):
    stroke = STROKES[name]
    sk = Sketch(base, CAM)
    edit = sk.draw(stroke)
    assert edit.kind == KINDS[name]
    out = sk.heightfield()
    sil = silhouette(out, CAM)
    cols = np.arange(CAM.width) + 0.5
    xy = stroke.xy
    order = np.argsort(xy[:, 0])
    stroke_y = np.interp(cols, xy[order, 0], xy[order, 1])
    # where the stroke rises clear of the old skyline, the new skyline is the stroke
    drawn = (cols > xy[:, 0].min() + 2) & (cols < xy[:, 0].max() - 2) & (stroke_y < base_silhouette - 3)
    assert drawn.sum() > 60
    err = distance_to_polyline(np.c_[cols, sil][drawn], xy)
    assert err.max() < 2.5, f"silhouette strays {err.max():.2f} px from the stroke"
    assert err.mean() < 0.5
    # the stroke's top is the terrain's top (a grid cell spans about 5 px here, so a sharp tip
    # between grid points loses up to half a cell times its slope)
    assert np.nanmin(sil) == pytest.approx(xy[:, 1].min(), abs=4.0)
    # and nothing outside the stroke's footprint changed, to the bit
    fp = edit.footprint(base.shape)
    assert fp.any() and not fp.all()
    np.testing.assert_array_equal(out.heights[~fp], base.heights[~fp])
    assert (out.heights[fp] >= base.heights[fp]).all()


def test_round_strokes_make_round_mountains_and_sharp_strokes_sharp_ones(base):
    round_ = Stroke("mountain", tuple((160 + 60 * np.cos(t), 120 - 70 * np.sin(t)) for t in np.linspace(np.pi, 0, 40)))
    sharp = Stroke("mountain", ((100, 120), (160, 50), (220, 120)))
    fullness = []
    for st in (round_, sharp):
        e = Sketch(base, CAM).draw(st)
        # the cross-section through the peak, across the ridge (the ridge runs along x here)
        r0, r1, c0, c1 = e.bbox
        col = int(np.argmax(e.delta.max(axis=0)))
        section = e.delta[:, col]
        fullness.append(section.sum() / (section.max() * np.count_nonzero(section)))
    assert fullness[0] > fullness[1] + 0.1  # the round mountain's section is fuller


def test_a_range_has_a_peak_per_maximum_and_a_saddle_between(base):
    e = Sketch(base, CAM).draw(STROKES["range"])
    crest = e.delta.max(axis=0)
    crest = crest[crest > 0]
    inner = (crest[1:-1] > crest[:-2]) & (crest[1:-1] >= crest[2:]) & (crest[1:-1] > 0.3 * crest.max())
    assert inner.sum() == 2
    assert len(e.info["peaks"]) == 5  # both ends, two peaks and the saddle


def test_strokes_stay_separable_undo_redo_remove_and_replay(base):
    a = Stroke("mountain", ((70, 120), (110, 60), (150, 120)))
    b = Stroke("mountain", ((170, 115), (220, 55), (270, 115)))
    sk = Sketch(base, CAM)
    ea, eb = sk.draw(a), sk.draw(b)
    both = sk.heights()
    np.testing.assert_allclose(both, base.heights + _dense(ea, base.shape) + _dense(eb, base.shape))
    sk.remove(0)  # take back the first stroke only: exactly the second one's change remains
    np.testing.assert_array_equal(sk.heights(), base.heights.astype(float) + _dense(eb, base.shape))
    assert sk.undo() is eb
    np.testing.assert_array_equal(sk.heights(), base.heights.astype(float))
    assert sk.redo() is eb and sk.undo() is eb and sk.undo() is None
    replayed = Sketch.replay(base, CAM, [a, b])
    np.testing.assert_array_equal(replayed.heights(), both)
    np.testing.assert_array_equal(sketch_terrain(base, CAM, [a, b]).heights, both.astype(np.float32))


def _dense(edit, shape):
    out = np.zeros(shape)
    edit.apply(out)
    return out


def test_a_concave_stroke_carves_a_valley(base):
    e = Sketch(base, CAM).draw(Stroke("valley", ((60, 110), (110, 140), (160, 150), (220, 140), (260, 110))))
    assert e.kind == "valley"
    assert e.delta.max() == 0.0 and e.delta.min() < -20.0
    # a mountain stroke that dips below the ground changes nothing
    nothing = Sketch(base, CAM).draw(Stroke("mountain", ((60, 110), (160, 150), (260, 130))))
    assert nothing.kind == "none" and not nothing.footprint(base.shape).any()


def hill_scene():
    n = 257
    y, x = np.mgrid[0:n, 0:n].astype(float)
    h = 10.0 + 1.0 * y + 30.0 * np.exp(-((y - 60.0) / 8.0) ** 2)  # ground rising to the north, a ridge across
    return Heightfield(h.astype(np.float32), spacing=10.0)


def test_a_river_runs_downhill_all_the_way_and_bridges_what_the_ridge_hides():
    base = hill_scene()
    cam = Camera(position=(1280.0, 100.0, 120.0), heading=0.0, pitch=0.0, fov=60.0, width=320, height=180)
    # a stroke up the screen: over the near slope, across the ridge's skyline, onto the slope beyond, into the sky
    stroke = Stroke("river", ((120, 175), (200, 60)), width=40.0, depth=3.0)
    xy = resample_polyline(stroke.xy, 1.0)  # the pixel steps the river takes along its stroke
    pts, ok = ground_points(base, cam, xy)
    assert not ok.all() and ok.sum() > 50  # the top of the stroke is sky
    ground_pts = pts[ok]
    jumps = np.hypot(*np.diff(ground_pts[:, :2], axis=0).T)
    k = int(np.argmax(jumps))
    assert jumps[k] > 150.0  # the ridge hides a stretch of ground
    a_, b_ = ground_pts[k, :2], ground_pts[k + 1, :2]
    sk = Sketch(base, cam)
    e = sk.draw(stroke)
    path, bed = np.array(e.info["path"]), np.array(e.info["bed"])
    assert (np.diff(bed) < 0).all()  # strictly downhill from source to mouth
    ground = _bilinear(base.heights.astype(float), path[:, 0] / 10.0, path[:, 1] / 10.0)
    assert ground[0] > ground[-1] and path[0, 1] > path[-1, 1]  # from the high far end toward the camera
    assert (bed <= ground - 3.0 + 1e-9).all()
    assert (ground - bed).max() > 10.0  # it cuts a gorge through the ridge rather than climbing it
    out = sk.heights()
    water = _bilinear(out, path[:, 0] / 10.0, path[:, 1] / 10.0)
    assert np.max(np.diff(water)) < 0.05  # the carved channel never climbs (bilinear noise only)
    # the water runs at its bed (bilinear sampling between grid points lags on steep stretches, and at the
    # very ends the banks round the channel off)
    assert (water - bed)[8:-8].max() < 0.2 and np.abs(water - bed).max() < 1.0
    # the bridge is straight seen from above: the hidden stretch lies on the segment from A to B
    hidden = (path[:, 1] > a_[1] + 1) & (path[:, 1] < b_[1] - 1)
    ab = b_ - a_
    rel = path[hidden] - a_
    off = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / np.hypot(*ab)
    assert hidden.sum() > 50 and off.max() < 1e-6
    assert e.delta.max() == 0.0
    fp = e.footprint(base.shape)
    np.testing.assert_array_equal(out[~fp], base.heights[~fp].astype(float))


def test_the_smoothing_brush_smooths_only_where_it_passes():
    rng = np.random.default_rng(5)
    base = Heightfield((rng.random((129, 129)) * 10).astype(np.float32), spacing=10.0)
    cam = Camera(position=(640.0, -100.0, 120.0), heading=0.0, pitch=-20.0, fov=60.0, width=320, height=180)
    sk = Sketch(base, cam)
    e = sk.draw(Stroke("smooth", ((60, 140), (260, 140)), radius=60.0, strength=1.0))
    out = sk.heights()
    fp = e.footprint(base.shape)
    path = np.array(e.info["path"])
    gy, gx = np.mgrid[0:129, 0:129] * 10.0
    near = np.hypot(gx[..., None] - path[:, 0], gy[..., None] - path[:, 1]).min(-1) < 12.0  # the brush's core
    assert near.sum() > 20 and fp[near].all()
    rough = lambda h: np.abs(h - neighbour_average(h))  # noqa: E731
    assert rough(out)[near].mean() < 0.5 * rough(base.heights)[near].mean()
    np.testing.assert_array_equal(out[~fp], base.heights[~fp].astype(float))


def test_noise_addition_with_the_two_strengths():
    h = np.array([[0, 0, 0], [0, 12, 0], [0, 0, 0]], float)
    # thesis weights: 1/6 for edge neighbours, 1/12 for corners; here the centre's neighbours are 0
    avg = neighbour_average(h)
    assert avg[1, 1] == pytest.approx(0.0)
    assert avg[0, 1] == pytest.approx(12 / 6 + 0)         # its edge neighbour (1, 1) plus replicated edges of 0
    assert avg[0, 0] == pytest.approx(12 / 12)            # the centre is its corner neighbour
    y, x = np.mgrid[0:65, 0:65].astype(float)
    terrain = 100.0 + 50.0 * np.sin(x / 8.0)
    plain = add_noise(terrain, noise_strength=0.0)
    np.testing.assert_allclose(plain, neighbour_average(terrain))
    weak = add_noise(terrain, noise_strength=0.0, terrain_strength=0.3)
    assert np.ptp(weak) == pytest.approx(0.3 * np.ptp(plain))   # smaller strength of the terrain: flatter
    noisy = add_noise(terrain, noise_strength=20.0, seed=3)
    swing = noisy - plain
    assert np.ptp(swing) <= 20.0 + 1e-9 and np.ptp(swing) > 10.0
    np.testing.assert_array_equal(noisy, add_noise(terrain, noise_strength=20.0, seed=3))
    assert not np.array_equal(noisy, add_noise(terrain, noise_strength=20.0, seed=4))
    hf = add_noise(Heightfield(terrain.astype(np.float32), spacing=5.0), 2.0)
    assert isinstance(hf, Heightfield) and hf.spacing == 5.0
    with pytest.raises(TerrainError, match="noise_strength"):
        add_noise(terrain, -1.0)


def test_strokes_from_yaml_with_lines_in_errors(tmp_path):
    text = "canvas: [640, 360]\nstrokes:\n  - {mode: mountain, points: [[0, 300], [100, 100], [200, 300]]}\n" \
           "  - mode: river\n    points: [[0, 350], [600, 340]]\n    width: 50\n"
    s = parse_strokes_yaml(text, "s.yaml")
    assert [st.mode for st in s.strokes] == ["mountain", "river"] and s.lines == (3, 4)
    assert s.strokes[1].width == 50.0
    half = s.for_image(320, 180)
    assert half[0].points[1] == (50.0, 50.0)
    with pytest.raises(SketchError) as err:
        parse_strokes_yaml("strokes:\n  - {mode: mountain, points: [[0, 1]]}\n  - {mode: lake, points: [[0, 1], [2, 3]]}\n",
                           "bad.yaml")
    assert err.value.line == 2 and err.value.stroke == 0 and "at least 2 points" in str(err.value)
    with pytest.raises(SketchError, match=r"bad.yaml:3: stroke 1: mode: expected one of"):
        parse_strokes_yaml("strokes:\n  - {mode: river, points: [[0, 1], [5, 5]]}\n  - {mode: lake, points: [[0, 1], [2, 3]]}\n",
                           "bad.yaml")
    with pytest.raises(SketchError, match="unknown key 'colour'"):
        parse_strokes_yaml("- {mode: river, points: [[0, 1], [2, 2]], colour: blue}")
    p = tmp_path / "s.yml"
    p.write_text(text)
    assert len(load_strokes(p).strokes) == 2
    with pytest.raises(SketchError, match="no such file"):
        load_strokes(tmp_path / "missing.svg")
    with pytest.raises(SketchError, match="expected .yaml, .yml or .svg"):
        load_strokes(tmp_path / "s.txt")
    e = pickle.loads(pickle.dumps(SketchError("m", "f.svg", 3, 1)))
    assert (e.path, e.line, e.stroke, str(e)) == ("f.svg", 3, 1, "f.svg:3: stroke 1: m")


SVG = """<?xml version="1.0"?>
<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
     width="1280" height="720" viewBox="0 0 640 360">
  <image href="frame.png" width="640" height="360"/>
  <g inkscape:label="Rivers" transform="translate(10, 20)">
    <path d="M 0 300 C 100 280 200 290 300 250" stroke="#2040ff" fill="none"/>
  </g>
  <polyline class="stroke mountain" points="100,300 200,100 300,300"/>
  <path data-mode="valley" data-width="80" d="m 400 200 l 50 40 l 50 -40"/>
  <line x1="0" y1="0" x2="10" y2="10" style="stroke:#1010f0;stroke-width:3"/>
  <g transform="scale(2)"><path d="M 10 10 H 20 V 20 Z"/></g>
</svg>"""


def test_strokes_from_svg_paths_polylines_groups_and_transforms(tmp_path):
    s = parse_svg(SVG, "draw.svg")
    assert s.canvas == (640.0, 360.0)
    assert [st.mode for st in s.strokes] == ["river", "mountain", "valley", "river", "mountain"]
    river = s.strokes[0].xy
    assert tuple(river[0]) == (10.0, 320.0) and tuple(river[-1]) == pytest.approx((310.0, 270.0))
    assert len(river) == 17  # the cubic flattened into 16 segments
    assert s.strokes[2].width == 80.0 and tuple(s.strokes[2].xy[-1]) == (500.0, 200.0)
    np.testing.assert_allclose(s.strokes[4].xy, [[20, 20], [40, 20], [40, 40], [20, 20]])
    assert s.for_image(320, 180)[1].points[1] == (100.0, 50.0)
    p = tmp_path / "draw.svg"
    p.write_text(SVG)
    assert len(load_strokes(p).strokes) == 5
    with pytest.raises(SketchError, match="not valid SVG"):
        parse_svg("<svg><path d='M 0 0 L 1 1'></svg>", "x.svg")
    with pytest.raises(SketchError, match="needs 2 numbers"):
        parse_svg('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 0 L 5"/></svg>', "x.svg")


def test_path_data_grammar():
    (a,) = parse_path_data("M10,10 l 10 0 h 5 v 5 H 40 V 0 z")
    np.testing.assert_allclose(a, [[10, 10], [20, 10], [25, 10], [25, 15], [40, 15], [40, 0], [10, 10]])
    (q,) = parse_path_data("M 0 0 Q 10 10 20 0 T 40 0")
    assert tuple(q[16]) == (20.0, 0.0) and q[8, 1] == pytest.approx(5.0) and q[24, 1] == pytest.approx(-5.0)
    (arc,) = parse_path_data("M 0 0 A 10 10 0 0 1 20 0")
    r = np.hypot(arc[:, 0] - 10, arc[:, 1])
    np.testing.assert_allclose(r, 10.0, atol=1e-9)  # a half circle about (10, 0)
    assert arc[len(arc) // 2, 1] < -9.0              # sweep 1 in y-down image space bulges upward
    (s_,) = parse_path_data("M0 0 C 0 10 10 10 10 0 S 20 -10 20 0")
    assert tuple(s_[-1]) == (20.0, 0.0) and s_[24, 1] < -5.0  # the reflected control point
    assert len(parse_path_data("M 0 0 1 1 2 2 M 5 5 6 6")) == 2  # implicit linetos, two subpaths


def test_bad_strokes_raise_sketch_errors(base):
    with pytest.raises(SketchError, match="does not lie on the terrain") as err:
        Sketch(base, CAM).draw(Stroke("mountain", ((100, 10), (150, 5))))  # first point in the sky
    assert err.value.stroke == 0 and isinstance(err.value, TerrainError)
    down = Camera(position=(1280.0, 1280.0, 500.0), pitch=-90.0, fov=60.0, width=64, height=64)
    with pytest.raises(SketchError, match="straight down"):
        Sketch(base, down).draw(Stroke("mountain", ((30, 30), (40, 20))))
    with pytest.raises(SketchError, match="fewer than two points"):
        Sketch(base, CAM).draw(Stroke("river", ((10, 5), (300, 5))))
    with pytest.raises(SketchError, match="strength"):
        Sketch(base, CAM).draw(Stroke("smooth", ((10, 150), (300, 150)), strength=2.0))


def test_sketch_source_builds_from_an_svg_and_adds_noise(tmp_path):
    from terrain.morph_sources import SketchCamera, SketchNoise, SketchSource

    svg = tmp_path / "s.svg"
    # drawn at twice the camera's size: the canvas scales to the image
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="640" height="360">'
                   '<polyline class="mountain" points="140,240 320,80 480,240"/></svg>')
    cam = SketchCamera(position=(1280.0, -300.0, 80.0), pitch=-3.0, fov=60.0, width=320, height=180)
    src = SketchSource(camera=cam, strokes=str(svg), size=257, cell=10.0)
    assert src.validate() == []
    hf = src.build()
    assert hf.metadata["sketch"][0]["kind"] == "mountain" and hf.spacing == 10.0
    sil = silhouette(hf, cam.camera())
    assert np.nanmin(sil) == pytest.approx(40.0, abs=3.0)  # the peak drawn at y = 80 of 360 → 40 of 180
    noisy = SketchSource(camera=cam, strokes=str(svg), size=257, cell=10.0, noise=SketchNoise(noise_strength=4.0)).build()
    assert 0 < np.abs(noisy.heights - hf.heights).max() < 10.0
    bad = SketchSource(camera=cam, strokes=str(tmp_path / "none.svg"), base=str(tmp_path / "b.ter"))
    fields = [f for f, _ in bad.validate()]
    assert fields == ["base", "strokes"]
    inline = SketchSource(camera=cam, strokes=(Stroke("mountain", ((70, 120), (160, 40), (240, 120))),),
                          size=257, cell=10.0)
    np.testing.assert_array_equal(inline.build().heights, hf.heights)


def test_farm_terrain_sketch_command(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_sketch import command
    from terrain import read_heightfield

    strokes = tmp_path / "s.yaml"
    strokes.write_text("strokes:\n  - {mode: mountain, points: [[70, 120], [160, 40], [240, 120]]}\n")
    cam = "{position: [1280, -300, 80], heading: 0, pitch: -3, fov: 60, width: 320, height: 180}"
    out = tmp_path / "out.ter"
    r = CliRunner().invoke(command, [str(strokes), "--camera", cam, "-o", str(out), "--cell", "10"])
    assert r.exit_code == 0, r.output
    assert "1 mountain" in r.output
    hf = read_heightfield(out)
    assert hf.shape == (257, 257) and hf.height_range()[1] > 100.0
    bad = tmp_path / "bad.ter"
    r = CliRunner().invoke(command, [str(strokes), "--camera", "{position: [0, 0]}", "-o", str(bad)])
    assert r.exit_code == 2 and "position needs 3 numbers" in r.output and not bad.exists()
    r = CliRunner().invoke(command, [str(strokes), "--camera", cam.replace("fov: 60", "fov: 200"), "-o", str(bad)])
    assert r.exit_code == 2 and "fov" in r.output and not bad.exists()
    strokes.write_text("strokes:\n  - {mode: mountain, points: [[100, 10], [150, 5]]}\n")  # starts in the sky
    r = CliRunner().invoke(command, [str(strokes), "--camera", cam, "-o", str(bad), "--cell", "10"])
    assert r.exit_code == 2 and "does not lie on the terrain" in r.output and "Traceback" not in r.output
    assert f"{strokes}:2: stroke 0: mountain:" in r.output
    assert not bad.exists()


def test_silhouette_with_a_banked_camera_an_offset_non_square_grid_and_a_right_to_left_stroke():
    y, x = np.mgrid[0:161, 0:301].astype(float)
    base = Heightfield((4 * np.sin(x / 9)).astype(np.float32), spacing=12.0, origin=(5000.0, -2000.0))
    cam = Camera(position=(4800.0, -1040.0, 90.0), heading=90.0, pitch=-2.0, bank=5.0, fov=70.0,
                 width=320, height=180)  # looking east along the long side of the grid, rolled right
    before = silhouette(base, cam)
    stroke = Stroke("mountain", ((250, 125), (200, 60), (150, 45), (90, 125)))
    sk = Sketch(base, cam)
    edit = sk.draw(stroke)
    sil = silhouette(sk.heightfield(), cam)
    cols = np.arange(cam.width) + 0.5
    xy = stroke.xy
    order = np.argsort(xy[:, 0])
    stroke_y = np.interp(cols, xy[order, 0], xy[order, 1])
    drawn = (cols > 92) & (cols < 248) & (stroke_y < before - 3)
    assert edit.kind == "mountain" and drawn.sum() > 60
    err = distance_to_polyline(np.c_[cols, sil][drawn], xy)
    assert err.max() < 2.5, err.max()
    fp = edit.footprint(base.shape)
    np.testing.assert_array_equal(sk.heightfield().heights[~fp], base.heights[~fp])


@pytest.mark.parametrize("module", ["terrain.sketch", "terrain.sketch.edits", "terrain.sketch.errors",
                                    "terrain.sketch.mountains", "terrain.sketch.noise", "terrain.sketch.raycast",
                                    "terrain.sketch.strokes", "terrain.sketch.svg"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_the_project_renderer_sees_the_same_skyline(base, base_silhouette):
    """Cross-check with farm's built-in renderer (an independent ray caster): its top-most terrain pixel
    per column agrees with the sketch's ray-march to a pixel, and so with the stroke."""
    renderers = pytest.importorskip("farm.renderers")
    stroke = STROKES["range"]
    sk = Sketch(base, CAM)
    sk.draw(stroke)
    hf = sk.heightfield()
    depth = renderers.render_heightfield(hf, CAM)["depth"]
    # only hits on the heightfield count (a renderer may put ground or water beyond its edges)
    gx, gy = np.meshgrid(np.arange(CAM.width) + 0.5, np.arange(CAM.height) + 0.5)
    rays = pixel_rays(CAM, np.c_[gx.ravel(), gy.ravel()]).reshape(CAM.height, CAM.width, 3)
    where = np.asarray(CAM.position) + np.where(np.isfinite(depth), depth, 0.0)[..., None] * rays
    x0, y0, x1, y1 = hf.extent
    hit = np.isfinite(depth) & (where[..., 0] >= x0) & (where[..., 0] <= x1) & (where[..., 1] >= y0) \
        & (where[..., 1] <= y1)
    seen = hit.any(axis=0)
    first = np.argmax(hit, axis=0).astype(float)       # the renderer's top-most terrain pixel (row)
    mine = np.ceil(silhouette(hf, CAM) - 0.5)           # the first pixel centre below the sketch's edge
    both = seen & np.isfinite(mine)
    assert both.sum() > 300
    assert np.abs(first - mine)[both].max() <= 1.0
    cols = np.arange(CAM.width) + 0.5
    xy = stroke.xy
    order = np.argsort(xy[:, 0])
    stroke_y = np.interp(cols, xy[order, 0], xy[order, 1])
    drawn = both & (cols > xy[:, 0].min() + 2) & (cols < xy[:, 0].max() - 2) & (stroke_y < base_silhouette - 3)
    edge = first[drawn]  # the boundary lies within the pixel above the first hit: y in [row, row + 1)
    err = distance_to_polyline(np.c_[cols[drawn], edge + 0.5], xy)
    assert err.max() < 3.5


# --- bad input and cost (issue 12) -----------------------------------------------------------------------

_HEAD = '<svg xmlns="http://www.w3.org/2000/svg" width="320" height="180">\n'


@pytest.mark.parametrize("body, expected", [
    ('<polyline class="river" points="1e300,100 2e300,50"/>',
     r"x.svg:2: stroke 0: <polyline>: points \(after transforms\): point 0 .* outside the expected range of ±1e\+06"),
    ('<g transform="skewX(90)">\n<polyline points="70,120 160,40 240,120"/></g>',
     r"x.svg:2: <g>: transform: skewX\(90\): the angle must lie strictly between -90 and 90"),
    ('<polyline id="r" class="river" data-width="1e308" points="20,160 300,150"/>',
     r"x.svg:2: stroke 0: <polyline id='r'>: data-width: expected 0 < width ≤ 1e\+06 metres, got 1e\+308"),
    ('<polyline class="smooth" data-radius="1e308" points="20,160 300,150"/>',
     r"data-radius: expected 0 < radius ≤ 1e\+06 metres"),
    ('<path d="M 0 0 L nan 5"/>', r"x.svg:2: <path>: d: unexpected character 'n' in path data at position 8"),
    ('<polyline points="0,0 inf,5"/>', r"x.svg:2: stroke 0: <polyline>: points: coordinates must be finite numbers"),
    ('<g transform="scale(1e10) scale(1e10)"><path d="M 0 0 L 1 1"/></g>', r"scale beyond ±1e12"),
    ('<g transform="rotate(1 2)"><path d="M 0 0 L 1 1"/></g>', r"rotate\(1 2\) takes 1 or 3 numbers, got 2"),
])
def test_bad_svg_values_name_the_element_attribute_line_and_range(body, expected):
    with pytest.raises(SketchError, match=expected):
        parse_svg(_HEAD + body + "</svg>", "x.svg")


def test_deeply_nested_groups_are_read_without_exhausting_the_stack():
    for depth in (1000, 20000):
        svg = _HEAD + "<g class='river'>" + "<g>" * depth + '<polyline points="1,2 3,4"/>' + "</g>" * (depth + 1) + "</svg>"
        (st,) = parse_svg(svg).strokes
        assert st.mode == "river" and st.points == ((1.0, 2.0), (3.0, 4.0))


def test_svg_strokes_carry_their_line_numbers_to_build_errors(tmp_path):
    from terrain.morph_sources import SketchCamera, SketchSource

    p = tmp_path / "s.svg"
    p.write_text(_HEAD + '<polyline points="70,120 160,40 240,120"/>\n\n<polyline class="mountain" '
                         'points="100,10 150,5"/></svg>')  # the second starts in the sky
    cam = SketchCamera(position=(1280.0, -300.0, 80.0), pitch=-3.0, width=320, height=180)
    with pytest.raises(SketchError, match=rf"{p}:4: stroke 1: mountain: the first point"):
        SketchSource(camera=cam, strokes=str(p), size=257, cell=10.0).build()


@pytest.mark.parametrize("text, expected", [
    ("strokes: &s\n  - {points: *s}\n", "recursive structure"),
    ("strokes: " + "[" * 5000 + "]" * 5000, "nested too deeply|maximum nesting depth"),
    ("? [1]\n: 2\n", "unhashable key"),
    ("strokes:\n  - {1: 2}\n", "unknown key 1"),
    ("strokes:\n  - {mode: [river], points: [[0, 0], [1, 1]]}\n", "mode: expected one of"),
    ("strokes:\n  - {points: [[0, 0], [1" + "0" * 400 + ", 1]]}\n", r"points\[1\]: .* outside the expected range"),
    ("strokes:\n  - {points: [[0, 0], [1, 1]], width: .inf}\n", "width: expected 0 < width"),
    ("canvas: [1e400, 5]\nstrokes: []\n", "canvas: expected"),
    ("strokes:\n  - \x07\n", "not valid YAML"),
    # an alias "bomb": nine shared copies per level, 9^8 pairs if expanded; refused at the first level
    ("strokes:\n  - &l0 [1, 2]\n" + "".join(f"  - &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n"
                                            for i in range(1, 9)) + "  - {points: *l8}\n",
     "expected a mapping"),
    ("strokes:\n  - {points: &p [[0, 0], [1, 1]]}\n  - {points: [*p, *p, *p]}\n", r"points\[0\]: expected an \[x, y\] pair"),
])
def test_hostile_yaml_stroke_files_are_errors_in_milliseconds(text, expected):
    import time

    t = time.perf_counter()
    with pytest.raises(SketchError, match=expected):
        parse_strokes_yaml(text, "s.yaml")
    assert time.perf_counter() - t < 1.0


def test_a_stroke_file_that_is_not_utf8_is_an_error(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_bytes("strokes: []\n".encode("utf-16"))
    with pytest.raises(SketchError, match=r"s.yaml: not UTF-8 text \(byte 0"):
        load_strokes(p)


def test_a_river_and_a_rotated_closed_mountain_leave_no_nan():
    # the mountain's rotated, closed outline reaches past the ends of its own skyline: points there saw an
    # infinite "top" and were lowered onto a NaN ray (issue 12)
    svg = (_HEAD + '<polygon class="mountain" transform="rotate(49.3 114 44)" points="247.7,156.9 189.9,129.4 '
           '172.2,160.3"/><polyline class="river" points="247,100 259,103"/></svg>')
    cam = Camera(position=(1280.0, -100.0, 120.0), pitch=-8.0, fov=60.0, width=320, height=180)
    out = sketch_terrain(Heightfield(np.zeros((257, 257), np.float32), 10.0), cam, parse_svg(svg).strokes)
    assert np.isfinite(out.heights).all() and out.nodata is None
    assert [e["kind"] for e in out.metadata["sketch"]] != []


def test_a_base_with_no_data_keeps_its_holes_and_strokes_stay_finite(base):
    holes = np.zeros(base.shape, bool)
    holes[200:, :20] = True
    h = base.heights.copy()
    h[holes] = np.nan
    out = sketch_terrain(Heightfield(h, base.spacing, nodata=holes), CAM, [STROKES["mountain"]])
    np.testing.assert_array_equal(out.nodata, holes)
    assert np.isfinite(out.heights[~holes]).all() and out.heights.max() > 50


def _scribble(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.standard_normal((n + 1, 2)) * 3, axis=0) + [160, 120]
    return np.c_[np.clip(p[:, 0], 20, 300), np.clip(p[:, 1], 60, 175)]


@pytest.mark.parametrize("mode", ["mountain", "river", "smooth"])
def test_a_200000_segment_scribble_resolves_in_seconds(mode):
    """Each mode's work grows with what the stroke draws, not with its length squared (issue 12: 20,000
    segments took 24 s). Before: mountain 8 s, river 33 s, smooth 20 s on this scribble; now about 1 s each."""
    import time

    cam = Camera(position=(1280.0, -100.0, 120.0), pitch=-8.0, fov=60.0, width=320, height=180)
    flat = Heightfield(np.zeros((257, 257), np.float32), 10.0)
    sketch_terrain(flat, cam, [Stroke(mode, tuple(map(tuple, _scribble(50).tolist())))])  # compiled
    stroke = Stroke(mode, tuple(map(tuple, _scribble(200_000).tolist())))
    t = time.perf_counter()
    out = sketch_terrain(flat, cam, [stroke])
    assert time.perf_counter() - t < 5.0
    assert np.isfinite(out.heights).all()


def test_the_vectorised_resampling_and_envelope_match_the_loops_they_replace():
    from terrain.sketch.mountains import envelope

    rng = np.random.default_rng(3)
    for _ in range(20):
        xy = rng.random((int(rng.integers(2, 40)), 2)) * 50
        step = float(rng.choice([0.3, 1.0, 4.0]))
        loop = [xy[:1]]
        for a, b in zip(xy[:-1], xy[1:]):
            n = max(1, int(np.ceil(np.hypot(*(b - a)) / step - 1e-9)))
            loop.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
        np.testing.assert_allclose(resample_polyline(xy, step), np.concatenate(loop), rtol=0, atol=1e-12)
        xs = np.linspace(-5, 55, 241)
        upper = np.full(len(xs), -np.inf)
        for (xa, ya), (xb, yb) in zip(xy[:-1], xy[1:]):
            (xa, ya), (xb, yb) = sorted(((xa, ya), (xb, yb)))
            on = (xs >= xa) & (xs <= xb)
            upper[on] = np.maximum(upper[on], np.interp(xs[on], [xa, xb], [ya, yb]))
        np.testing.assert_allclose(envelope(xs, xy[:, 0].copy(), xy[:, 1].copy(), True), upper, atol=1e-9)


@pytest.mark.parametrize("args, expected", [
    (["--size", "100000000"], "--size: expected 2..65536 grid points"),
    (["--altitude", "1e39"], "--altitude: expected metres within ±1e6"),
    (["--noise", "1e308"], "--noise: expected 0 ≤ noise_strength ≤ 1e6"),
    (["--camera", "{position: [1e308, 0, 60]}"], "position: expected [x, y, z], each finite within ±1e+09 m"),
    (["--camera", "{position: [0, 0, 60], heading: .nan}"], "heading: expected degrees"),
    (["--camera", "{position: [0, 0, 60], width: 1000000000}"], "image size must be 1..65536 pixels"),
])
def test_sketch_command_bounds_every_number_before_allocating(tmp_path, args, expected):
    from click.testing import CliRunner

    from farm.cli.terrain_sketch import command

    strokes = tmp_path / "s.yaml"
    strokes.write_text("strokes:\n  - {mode: mountain, points: [[70, 120], [160, 40], [240, 120]]}\n")
    cam = ["--camera", "{position: [1280, -300, 80], pitch: -3, width: 320, height: 180}"]
    r = CliRunner().invoke(command, [str(strokes), "-o", str(tmp_path / "o.exr"), *cam, *args])
    assert r.exit_code == 2 and expected in r.output, r.output
    assert not (tmp_path / "o.exr").exists()


def test_reading_stroke_files_does_not_import_the_numba_kernels():
    """``farm validate`` reads a sketch's stroke file; the ray-march and envelope kernels load only to draw."""
    import subprocess
    import sys

    code = ("import sys, terrain.morph_sources, terrain.sketch.strokes, terrain.sketch.svg;"
            "from terrain.sketch import load_strokes, Stroke; print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr


def test_an_entity_bomb_in_an_svg_is_refused_quickly():
    import time

    ents = '<!ENTITY a0 "xxxxxxxxxx">' + "".join(f'<!ENTITY a{i} "' + f"&a{i - 1};" * 10 + '">' for i in range(1, 10))
    svg = (f'<?xml version="1.0"?><!DOCTYPE svg [{ents}]><svg xmlns="http://www.w3.org/2000/svg">'
           '<path class="&a9;" d="M0 0 L1 1"/></svg>')
    t = time.perf_counter()
    with pytest.raises(SketchError, match=r"b.svg:1: not valid SVG/XML: limit on input amplification"):
        parse_svg(svg, "b.svg")
    assert time.perf_counter() - t < 1.0
