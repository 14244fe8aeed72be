"""Beier–Neely terrain morphing: analytic cases, a hand-computed case, and the numpy reference."""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from terrain import Heightfield, TerrainError
from terrain.morph import MorphError, MorphLineError, _morph_numpy, blend, morph, warp, warp_coords


def bump(nx, ny, cx, cy, r=4.0):
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    return np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))


def centroid(h):
    y, x = np.mgrid[0:h.shape[0], 0:h.shape[1]].astype(float)
    w = np.clip(h, 0, None) ** 4
    return float((w * x).sum() / w.sum()), float((w * y).sum() / w.sum())


LINES = np.array([[[10, 8], [30, 12]], [[40, 30], [45, 5]], [[5, 35], [25, 38]]], float)


def test_identical_lines_give_a_pure_cross_fade():
    rng = np.random.default_rng(1)
    h, g = rng.random((40, 56)), rng.random((40, 56))
    for mu in (0.0, 0.3, 0.8, 1.0):
        np.testing.assert_allclose(morph(h, g, LINES, LINES, mu), blend(h, g, mu), atol=1e-9)


def test_mu_0_and_1_reproduce_the_inputs():
    rng = np.random.default_rng(2)
    h, g = rng.random((40, 56)), rng.random((40, 56))
    moved = LINES + rng.normal(0, 3, LINES.shape)
    np.testing.assert_allclose(morph(h, g, LINES, moved, 0.0), h, atol=1e-9)
    np.testing.assert_allclose(morph(h, g, LINES, moved, 1.0), g, atol=1e-9)


@pytest.mark.parametrize("mu", [0.0, 0.25, 0.6, 1.0])
def test_translated_lines_move_features_by_mu_t(mu):
    nx, ny = 90, 50                      # not square: x runs along the 90 columns
    t = np.array([30.0, 12.0])
    start = bump(nx, ny, 25.0, 15.0)
    stop = bump(nx, ny, 25.0 + t[0], 15.0 + t[1])
    lines = np.array([[[20, 10], [30, 20]], [[10, 40], [70, 35]], [[60, 5], [62, 25]]], float)
    out = morph(start, stop, lines, lines + t, mu)
    cx, cy = centroid(out)
    assert cx == pytest.approx(25.0 + mu * t[0], abs=0.05)
    assert cy == pytest.approx(15.0 + mu * t[1], abs=0.05)
    expected = bump(nx, ny, 25.0 + mu * t[0], 15.0 + mu * t[1])
    assert np.abs(out - expected).max() < 0.02  # bilinear resampling of a smooth bump
    # the warped start alone moves by mu·t too, whatever the stop surface holds
    warped = morph(start, np.zeros_like(start), lines, lines + t, mu) / max(1 - mu, 1e-12)
    if mu < 1:
        assert centroid(warped) == pytest.approx((25.0 + mu * t[0], 15.0 + mu * t[1]), abs=0.05)


def test_one_rotated_line_gives_a_rigid_rotation():
    n = 41
    c = (n - 1) / 2
    rng = np.random.default_rng(3)
    h = rng.random((n, n))
    line = np.array([[[c - 6, c - 2], [c + 8, c + 3]]])
    # rotate the line by +90° about the centre: (x, y) -> (c - (y - c), c + (x - c))
    rot = np.stack([c - (line[..., 1] - c), c + (line[..., 0] - c)], axis=-1)
    out = warp(h, line, rot)
    # what was at (x, y) is now at R(x, y): out[yy, xx] = h[y, x] with x = c + (yy - c), y = c - (xx - c)
    yy, xx = np.mgrid[0:n, 0:n]
    expected = h[(c - (xx - c)).astype(int), (c + (yy - c)).astype(int)]
    np.testing.assert_allclose(out, expected, atol=1e-9)
    # morphing a surface to its own rotation: at mu = 1 the warped start is the stop surface
    full = morph(h, np.zeros_like(h), line, rot, 1.0)
    np.testing.assert_allclose(full, 0.0)
    np.testing.assert_allclose(morph(h, expected, line, rot, 1.0), expected, atol=1e-9)


def test_rotation_by_30_degrees_of_a_smooth_surface():
    nx, ny = 81, 61
    cx, cy = 40.0, 30.0
    th = math.radians(30)
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    f = lambda x, y: np.sin(x / 7.0) + np.cos(y / 5.0) + 0.01 * x * y  # noqa: E731
    line = np.array([[[cx - 10, cy], [cx + 10, cy]]])
    rot = np.stack([cx + math.cos(th) * (line[..., 0] - cx) - math.sin(th) * (line[..., 1] - cy),
                    cy + math.sin(th) * (line[..., 0] - cx) + math.cos(th) * (line[..., 1] - cy)], -1)
    out = warp(f(x, y), line, rot)
    bx = cx + math.cos(th) * (x - cx) + math.sin(th) * (y - cy)   # R⁻¹ applied to the grid
    by = cy - math.sin(th) * (x - cx) + math.cos(th) * (y - cy)
    inside = (bx >= 0) & (bx <= nx - 1) & (by >= 0) & (by <= ny - 1)
    assert np.abs(out - f(bx, by))[inside].max() < 0.02


def test_hand_computed_three_line_case():
    # start = x + 10 y and stop = 3 x − y are planes: bilinear sampling returns them exactly,
    # so the morphed height at one point shows both warped points. a = 1, b = 1, p = 1: w = length / (1 + dist).
    nx, ny = 12, 10
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    start, stop = x + 10 * y, 3 * x - y
    ls = [[[2, 2], [6, 2]], [[8, 1], [8, 9]], [[1, 8], [3, 8]]]
    lt = [[[2, 4], [6, 4]], [[10, 1], [10, 9]], [[1, 8], [1, 6]]]
    # point X = (5, 5), mu = 0.5; intermediate lines [[2,3],[6,3]], [[9,1],[9,9]], [[1,8],[2,7]]
    # line 1: u = 0.75, v = 2, dist 2, w = 4/3; start point (5, 4), stop point (5, 6)
    # line 2: u = 0.5, v = 4, dist 4, w = 8/5; start point (4, 5), stop point (6, 5)
    # line 3: u = 3.5 (past Q = (2, 7)), v = 1/√2, dist = √13, w = √2 / (1 + √13);
    #         start point (1, 8) + 3.5·(2, 0) + (1/√2)·(0, 1); stop point (1, 8) + 3.5·(0, −2) + (1/√2)·(1, 0)
    w = np.array([4 / 3, 8 / 5, math.sqrt(2) / (1 + math.sqrt(13))])
    ps = np.array([[5, 4], [4, 5], [8, 8 + 1 / math.sqrt(2)]])
    pt = np.array([[5, 6], [6, 5], [1 + 1 / math.sqrt(2), 1]])
    xs = (w[:, None] * ps).sum(0) / w.sum()
    xt = (w[:, None] * pt).sum(0) / w.sum()
    expected = 0.5 * (xs[0] + 10 * xs[1]) + 0.5 * (3 * xt[0] - xt[1])
    out = morph(start, stop, ls, lt, 0.5, a=1.0, b=1.0, p=1.0)
    assert out[5, 5] == pytest.approx(expected, abs=1e-9)
    coords = warp_coords((ny, nx), interpolate(ls, lt, 0.5), ls, a=1.0, b=1.0, p=1.0)
    assert coords[:, 5, 5] == pytest.approx(xs, abs=1e-12)


def interpolate(ls, lt, mu):
    return (1 - mu) * np.asarray(ls, float) + mu * np.asarray(lt, float)


def test_numba_kernel_matches_the_numpy_reference_on_a_non_square_grid():
    rng = np.random.default_rng(4)
    h, g = rng.random((37, 61)), rng.random((37, 61))
    ls = rng.random((6, 2, 2)) * [61, 37]
    lt = ls + rng.normal(0, 4, ls.shape)
    for mu in (0.1, 0.5, 0.9):
        np.testing.assert_allclose(morph(h, g, ls, lt, mu, a=0.5, b=1.5, p=0.3),
                                   _morph_numpy(h, g, ls, lt, mu, a=0.5, b=1.5, p=0.3), atol=1e-10)


def test_heightfields_in_heightfield_out_and_arrays_keep_dtype():
    h = Heightfield(np.zeros((5, 7), np.float32), spacing=12.5, origin=(100.0, 200.0))
    g = Heightfield(np.ones((5, 7), np.float32), spacing=12.5)
    out = morph(h, g, [[[1, 1], [3, 2]]], [[[2, 1], [4, 2]]], 0.5)
    assert isinstance(out, Heightfield) and out.spacing == 12.5 and out.origin == (100.0, 200.0)
    np.testing.assert_allclose(out.heights, 0.5)
    assert morph(np.zeros((4, 4)), np.zeros((4, 4)), [], [], 0.5).dtype == np.float64
    assert isinstance(blend(h, g, 0.25), Heightfield)


def test_zero_length_lines_are_errors_not_nans():
    h = np.zeros((10, 12))
    with pytest.raises(MorphLineError) as err:
        morph(h, h, [[[1, 1], [5, 5]], [[3, 3], [3, 3]]], [[[1, 1], [5, 5]], [[3, 3], [4, 4]]], 0.5)
    assert err.value.index == 1 and err.value.which == "start" and isinstance(err.value, TerrainError)
    again = pickle.loads(pickle.dumps(err.value))
    assert str(again) == str(err.value) and again.index == 1
    # a line reversed between start and stop collapses to a point half way
    with pytest.raises(MorphLineError, match="intermediate"):
        morph(h, h, [[[1, 1], [5, 5]]], [[[5, 5], [1, 1]]], 0.5)
    assert np.isfinite(morph(h, h, [[[1, 1], [5, 5]]], [[[5, 5], [1, 1]]], 0.25)).all()


def test_bad_inputs_raise_morph_errors():
    h = np.zeros((10, 12))
    with pytest.raises(MorphError, match="same shape"):
        morph(h, np.zeros((12, 10)), [], [], 0.5)
    with pytest.raises(MorphError, match="mu"):
        morph(h, h, [], [], 1.5)
    with pytest.raises(MorphError, match="pair up"):
        morph(h, h, [[[0, 0], [1, 1]]], [[[0, 0], [1, 1]]] * 2, 0.5)
    with pytest.raises(MorphError, match=r"\(n, 2, 2\)"):
        morph(h, h, [[0, 0, 1]], [[0, 0, 1]], 0.5)
    with pytest.raises(MorphError, match="positive"):
        morph(h, h, [[[0, 0], [1, 1]]], [[[0, 0], [1, 1]]], 0.5, a=0.0)
    assert pickle.loads(pickle.dumps(MorphError("x"))).message == "x"


def test_morph_source_builds_one_terrain_per_mu_from_files_or_seeds(tmp_path):
    from terrain import write_heightfield
    from terrain.morph_sources import MorphSource

    pair = (((8.0, 8.0), (24.0, 8.0)), ((12.0, 14.0), (28.0, 14.0)))
    src = MorphSource(from_=1, to=2, size=41, rows=33, cell=20.0, lines=(pair,))
    assert src.validate() == [] and MorphSource.per_frame is True
    start, stop = src.endpoints()
    assert start.shape == (33, 41)
    np.testing.assert_allclose(src.build(0.0).heights, start.heights, atol=1e-4)
    np.testing.assert_allclose(src.build(1.0).heights, stop.heights, atol=1e-4)
    mid = src.build(0.5)
    assert mid.spacing == 20.0 and mid.metadata["mu"] == 0.5
    expected = morph(start.heights, stop.heights, [pair[0]], [pair[1]], 0.5)
    np.testing.assert_allclose(mid.heights, expected, atol=1e-4)
    np.testing.assert_allclose(MorphSource(from_=1, to=2, size=41, rows=33, cell=20.0, method="blend").build(0.25).heights,
                               blend(start.heights, stop.heights, 0.25), atol=1e-4)
    # files work the same way
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    write_heightfield(a, start)
    write_heightfield(b, stop)
    from_files = MorphSource(from_=str(a), to=str(b), lines=(pair,))
    assert from_files.validate() == []
    np.testing.assert_allclose(from_files.build(0.5).heights, mid.heights, atol=1e-3)
    bad = MorphSource(from_=str(tmp_path / "none.ter"), to="", lines=((pair[0], (pair[1][0], pair[1][0])),), a=0.0)
    problems = bad.validate()
    assert [f for f, _ in problems] == ["from_", "to", "lines", "a"]
    assert "pair 0: the stop line has zero length" in problems[2][1]


def test_sources_and_eroders_are_registered():
    import terrain
    from terrain.erosion import HydraulicErosion, ThermalErosion
    from terrain.morph_sources import MorphSource, SketchSource, register
    from terrain.pipe_erosion import PipeErosion

    sources, eroders = {}, {}
    register(sources, eroders)
    assert sources == {"morph": MorphSource, "sketch": SketchSource}
    assert eroders == {"thermal": ThermalErosion, "hydraulic": HydraulicErosion, "pipe": PipeErosion}
    assert terrain.SOURCES["morph"] is MorphSource and terrain.ERODERS["thermal"] is ThermalErosion


@pytest.mark.parametrize("module", ["terrain.morph", "terrain.erosion", "terrain.morph_sources"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_property_endpoints_and_identity_for_any_lines():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    rng = np.random.default_rng(11)
    h, g = rng.random((23, 31)), rng.random((23, 31))
    coord = st.floats(-5.0, 35.0, allow_nan=False)
    line = st.tuples(st.tuples(coord, coord), st.tuples(coord, coord)).filter(
        lambda ln: math.hypot(ln[1][0] - ln[0][0], ln[1][1] - ln[0][1]) > 0.5)

    @settings(max_examples=25, deadline=None)
    @given(st.lists(st.tuples(line, line), min_size=1, max_size=4), st.floats(0.0, 1.0))
    def check(pairs, mu):
        ls = np.array([p[0] for p in pairs])
        lt = np.array([p[1] for p in pairs])
        np.testing.assert_allclose(morph(h, g, ls, ls, mu), blend(h, g, mu), atol=1e-9)
        np.testing.assert_allclose(morph(h, g, ls, lt, 0.0), h, atol=1e-9)
        np.testing.assert_allclose(morph(h, g, ls, lt, 1.0), g, atol=1e-9)
        try:
            out = morph(h, g, ls, lt, mu)
        except MorphLineError as exc:  # only when an intermediate line really collapses
            assert exc.which.startswith("intermediate")
            return
        assert np.isfinite(out).all()
        lo, hi = min(h.min(), g.min()), max(h.max(), g.max())
        assert lo - 1e-9 <= out.min() and out.max() <= hi + 1e-9  # bilinear samples and a convex blend

    check()


MORPH_SPEC = """
name: drift
output: out
frames: 1-5
terrain:
  morph:
    from: 3
    to: 4
    size: 33
    lines:
      - [[[4, 4], [20, 4]], [[6, 8], [22, 8]]]
  erode: {thermal: {iterations: 2}}
camera:
  keyframes:
    - {frame: 1, position: [300, 100, 900], heading: 40, pitch: -30, fov: 70}
view:
  mono: {width: 32, height: 18}
render:
  engine: builtin
  format: png
"""


def test_a_morph_job_plans_one_terrain_per_frame_and_renders_depend_on_their_own(tmp_path):
    renderers = pytest.importorskip("farm.renderers")
    from jobs import plan
    from jobs.spec import parse_spec

    spec = parse_spec(MORPH_SPEC, str(tmp_path / "drift.yaml"), renderers.RENDERERS)
    graph = plan(spec)
    tasks = list(graph.tasks.values()) if isinstance(graph.tasks, dict) else list(graph.tasks)
    terrain_tasks = {t.id: t for t in tasks if t.kind == "terrain"}
    assert [t.params["mu"] for t in terrain_tasks.values()] == [0.0, 0.25, 0.5, 0.75, 1.0]
    for t in tasks:
        if t.kind == "render":
            deps = [d for d in t.deps if d in terrain_tasks]
            assert len(deps) == 1 and terrain_tasks[deps[0]].frame == t.frame
    first = next(iter(terrain_tasks.values()))
    src = first.params["source"]
    hf = src.build(first.params["mu"])
    for _name, eroder in first.params["erode"]:
        hf = eroder.apply(hf)
    np.testing.assert_allclose(hf.heights, _thermal_of(src.endpoints()[0], 2), atol=1e-3)


def _thermal_of(hf, iterations):
    from terrain.erosion import thermal_erosion

    return thermal_erosion(hf, iterations=iterations)[0].heights
