"""CNC milling: gouge-free toolpaths checked by simulating the G-code on a finer grid than it was planned on."""
from __future__ import annotations

from pathlib import Path

import re

import matplotlib.cbook
import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from projections.imageio import read_image
from terrain import Heightfield, TerrainParameterError, read_heightfield
from terrain.milling import MillSettings, plan_milling, render_toolpath, simulate_cut, tool_tip_surface, write_gcode

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)
_WORD = re.compile(r"([GXYZFMS])(-?\d+(?:\.\d+)?)")


def parse_gcode(text: str, safe: float):
    """(radius, (N, 3) feed polyline) per continuous cut, checking that every rapid is at the safe height."""
    moves, radius, pos, current = [], None, {"X": 0.0, "Y": 0.0, "Z": safe}, None
    for line in text.splitlines():
        m = re.search(r"ball-end radius ([\d.]+) mm", line)
        if m:
            radius = float(m.group(1))
        code = line.split("(")[0].strip()
        if not code:
            continue
        words = dict((k, float(v)) for k, v in _WORD.findall(code))
        g = words.get("G")
        if g == 0:
            if "X" in words or "Y" in words:
                assert pos["Z"] == pytest.approx(safe), f"rapid in XY below the safe height: {line}"
            pos.update({k: words[k] for k in "XYZ" if k in words})
            if current is not None:
                moves.append((radius, np.array(current)))
                current = None
        elif g == 1:
            if current is None:
                current = [[pos["X"], pos["Y"], pos["Z"]]]
            pos.update({k: words[k] for k in "XYZ" if k in words})
            current.append([pos["X"], pos["Y"], pos["Z"]])
    return moves


def model_surface(hf: Heightfield, s: MillSettings, res: float):
    """The terrain as the model's surface in G-code Z on a grid ``res`` apart over the whole block, sampled
    independently (RegularGridInterpolator); the model centred on the block, NaN beyond its footprint."""
    ny, nx = hf.shape
    scale = min(s.stock[0] / ((nx - 1) * hf.spacing), s.stock[1] / ((ny - 1) * hf.spacing))
    mx, my = (nx - 1) * hf.spacing * scale, (ny - 1) * hf.spacing * scale
    ox, oy = (s.stock[0] - mx) / 2, (s.stock[1] - my) / 2
    xs = np.arange(0, s.stock[0] + 1e-9, res)
    ys = np.arange(0, s.stock[1] + 1e-9, res)
    f = RegularGridInterpolator((np.arange(ny) * hf.spacing * scale, np.arange(nx) * hf.spacing * scale),
                                hf.heights.astype(np.float64), bounds_error=False, fill_value=np.nan)
    yy, xx = np.meshgrid(ys - oy, xs - ox, indexing="ij")
    h = f(np.column_stack([yy.ravel(), xx.ravel()])).reshape(yy.shape)
    lo = float(np.nanmin(hf.heights))
    return s.base + (h - lo) * scale * s.exaggeration - s.stock[2]


def gouge(cut: np.ndarray, terrain: np.ndarray) -> float:
    """How far the cut goes below the terrain (≤ 0 is no gouge), over the model's footprint."""
    return float(np.nanmin(cut - terrain))


def check_job(hf: Heightfield, s: MillSettings, sim_res: float):
    job = plan_milling(hf, s)
    text = job.gcode()
    lines = text.splitlines()
    assert "G21 G90 G17 G94" in lines and lines[-1] == "M30"
    moves = parse_gcode(text, s.safe_height)
    assert {r for r, _ in moves} == ({s.rough_radius, s.tool_radius} if s.roughing else {s.tool_radius})
    terrain = model_surface(hf, s, sim_res)
    cut = simulate_cut(moves, terrain.shape, sim_res, top=0.0, step=sim_res * 0.6)
    return job, moves, terrain, cut


def test_simulator_against_a_straight_groove():
    # a ball of radius 2 dragged along x at tip height −1 cuts z = −1 + 2 − √(4 − dy²) within 2 of the line
    res = 0.05
    cut = simulate_cut([(2.0, np.array([[0.0, 5.0, -1.0], [10.0, 5.0, -1.0]]))], (201, 201), res, top=0.0, step=0.01)
    dy = np.arange(201) * res - 5.0
    expect = np.where(np.abs(dy) < 2, np.minimum(0.0, -1 + 2 - np.sqrt(np.maximum(4 - dy**2, 0))), 0.0)
    assert np.allclose(cut[:, 100], expect, atol=1e-9)


def test_tool_tip_of_a_spike_is_the_ball_and_of_a_plane_is_offset():
    s = np.zeros((41, 41))
    s[20, 20] = 5.0
    t = tool_tip_surface(s, 2.0, 0.1)
    d = np.hypot(*np.meshgrid(np.arange(41) * 0.1 - 2.0, np.arange(41) * 0.1 - 2.0))
    expect = np.where(d <= 2.0, 5.0 + np.sqrt(np.maximum(4 - d * d, 0)) - 2.0, 0.0)
    assert np.allclose(np.maximum(t, 0), np.maximum(expect, 0), atol=1e-12)
    # plane of slope a: a ball resting on it has its tip r(√(1+a²) − 1) above the plane
    a, r, res = 0.5, 2.0, 0.05
    x = np.arange(200) * res
    plane = np.tile(a * x, (3, 1))
    tip = tool_tip_surface(plane, r, res)
    lift = (tip - plane)[1, 60:140]
    assert np.allclose(lift, r * (np.sqrt(1 + a * a) - 1), atol=a * res)


@pytest.fixture(scope="module")
def sunset():
    return read_heightfield(SUNSET)


def test_sunset_cut_never_below_terrain(sunset):
    s = MillSettings(stock=(40, 40, 15), exaggeration=1.0, base=3, tool_radius=1.0, stepover=0.5, stepdown=3, resolution=0.2)
    job, moves, terrain, cut = check_job(sunset, s, 0.07)
    below = gouge(cut, terrain)
    assert below >= -1e-9, f"cut {-below:.4f} mm below the terrain"
    excess = cut - terrain
    assert np.nanmedian(excess) < 0.4  # and it does cut close to the surface (steep: 10 mm relief in 40 mm)
    assert np.all(cut < 0)  # the whole top of the block was milled
    assert job.size == pytest.approx((40, 40, (sunset.height_range()[1] - sunset.height_range()[0]) * 40 / 7680), abs=1e-6)


def test_jacksboro_dem_cut_never_below_terrain():
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))["elevation"]
    assert dem.shape == (344, 403) and dem.dtype == np.int16
    hf = Heightfield(dem[::-1].astype(np.float32), spacing=90.0)
    s = MillSettings(stock=(50, 45, 12), exaggeration=3.0, base=2, tool_radius=0.8, rough_tool_radius=1.5, stepover=0.4, resolution=0.2)
    job, moves, terrain, cut = check_job(hf, s, 0.07)
    assert gouge(cut, terrain) >= -1e-9
    assert np.nanmedian(cut - terrain) < 0.4


def test_roughing_leaves_the_allowance():
    yy, xx = np.mgrid[0:33, 0:33]
    hill = Heightfield(120.0 * np.exp(-((xx - 16.0) ** 2 + (yy - 12.0) ** 2) / 60.0), spacing=10.0)
    s = MillSettings(stock=(32, 32, 20), base=2, tool_radius=1.0, stepover=0.5, allowance=0.8, stepdown=4, resolution=0.25)
    job = plan_milling(hill, s)
    rough = [(p.tool_radius, c) for p in job.passes if p.name == "roughing" for c in p.cuts]
    terrain = model_surface(hill, s, 0.1)
    cut = simulate_cut(rough, terrain.shape, 0.1, top=0.0, step=0.05)
    assert gouge(cut, terrain) >= 0.8 - 1e-6
    layers = sorted({round(float(c[:, 2].min()), 3) for _, c in rough})
    assert len(layers) >= 3  # cut in several step-downs
    _, _, terrain, cut = check_job(hill, s, 0.1)
    assert gouge(cut, terrain) >= -1e-9


def test_too_tall_model_and_bad_settings():
    hf = Heightfield(np.array([[0.0, 1000.0], [0.0, 0.0]]), spacing=100.0)
    with pytest.raises(TerrainParameterError, match="exaggeration ≤"):
        plan_milling(hf, MillSettings(stock=(100, 100, 10), exaggeration=1.0))
    assert "stepover" in dict(MillSettings(tool_radius=1, stepover=3).validate())
    with pytest.raises(TerrainParameterError) as ei:
        plan_milling(hf, MillSettings(resolution=0))
    assert ei.value.name == "resolution"


def test_gcode_file_and_picture(sunset, tmp_path):
    s = MillSettings(stock=(30, 30, 10), base=2, tool_radius=1.0, stepover=1.0, resolution=0.3)
    job = plan_milling(sunset, s)
    write_gcode(tmp_path / "m.nc", job)
    assert (tmp_path / "m.nc").read_text() == job.gcode()
    render_toolpath(job, tmp_path / "m.png")
    img = read_image(tmp_path / "m.png").pixels
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[1] > 800 and img.std() > 0.05
    st = job.stats()
    assert st["cuts"] >= 2 and st["deepest_z_mm"] > -10 and st["estimated_minutes"] > 0


def test_the_check_catches_a_path_compensated_only_at_its_samples(sunset):
    """Plain dilation at the samples gouges between them on steep ground; the simulation sees it."""
    from terrain.milling.model import sample_model
    from terrain.milling.plan import _raster

    s = MillSettings(stock=(40, 40, 15), base=3, tool_radius=1.0, stepover=0.5, resolution=0.25, roughing=False)
    m = sample_model(sunset, s)
    assert m.steps == (0.25, 0.25) and m.offset == (0.0, 0.0)
    naive = _raster(tool_tip_surface(m.surface, 1.0, 0.25), m.steps, 2)
    terrain = model_surface(sunset, s, 0.07)
    cut = simulate_cut([(1.0, c) for c in naive], terrain.shape, 0.07, top=0.0, step=0.04)
    assert gouge(cut, terrain) < -0.05


# -- the block, the Z reference and no-data (issue 12) -----------------------------------------------
def gcode_words(text: str, letter: str) -> np.ndarray:
    """Every value of ``letter`` in the G-code's commands (comments dropped)."""
    vals = [float(v) for line in text.splitlines() for k, v in _WORD.findall(line.split("(")[0]) if k == letter]
    return np.array(vals)


def test_comments_are_plain_and_never_nest():
    hf = Heightfield(np.random.default_rng(3).uniform(0, 40, (12, 20)), spacing=10.0,
                     nodata=np.eye(12, 20, dtype=bool))
    text = plan_milling(hf, MillSettings(stock=(40, 40, 12), base=2, tool_radius=1, resolution=0.5, stepover=1,
                                         nodata="skip")).gcode()
    assert text.isascii()
    for line in text.splitlines():
        depth = 0
        for ch in line:
            depth += (ch == "(") - (ch == ")")
            assert 0 <= depth <= 1, f"nested or unbalanced comment: {line}"
        assert depth == 0, line


def test_toolpath_stays_on_the_block_and_a_narrow_model_is_centred():
    # 370 × 400 m on a 150 mm square block: 138.75 × 150 mm, 277.5 half-mm steps across (the old planner's
    # rows, as far apart as its columns, then ran 0.23 mm past the north edge of the block)
    y, x = np.mgrid[0:41, 0:38].astype(float)
    hf = Heightfield(30 * np.sin(x / 6) * np.cos(y / 7) + 80, spacing=10.0)
    s = MillSettings(stock=(150, 150, 30), base=3, tool_radius=1.5, stepover=1.5, resolution=0.5)
    job, moves, terrain, cut = check_job(hf, s, 0.1)
    text = job.gcode()
    xs, ys = gcode_words(text, "X"), gcode_words(text, "Y")
    assert xs.min() >= 0 and ys.min() >= 0 and xs.max() <= 150 and ys.max() <= 150
    ox = (150 - 138.75) / 2
    fin = np.concatenate(job.passes[-1].cuts)
    assert fin[:, 0].min() == pytest.approx(ox) and fin[:, 0].max() == pytest.approx(150 - ox)
    assert fin[:, 1].min() == pytest.approx(0) and fin[:, 1].max() == pytest.approx(150)
    assert job.offset == pytest.approx((ox, 0.0)) and job.steps[1] == 0.5 and job.steps[0] <= 0.5
    assert f"model's south-west corner at X{ox:.3f} Y0.000" in text
    [warning] = job.warnings
    assert "5.62 mm wide at the west and east" in warning and f"(warning: {warning})" in text
    assert gouge(cut, terrain) >= -1e-9  # the centred model is still never gouged
    assert np.nanmedian(cut - terrain) < 0.4


def test_the_roughing_removes_the_stock_top_so_every_tool_is_set_on_the_spoilboard(sunset):
    s = MillSettings(stock=(40, 40, 15), base=3, tool_radius=1.0, stepover=1.0, stepdown=3, resolution=0.3)
    job = plan_milling(sunset, s)
    rough = [(p.tool_radius, c) for p in job.passes if p.name == "roughing" for c in p.cuts]
    res = 0.1
    top = simulate_cut(rough, (401, 401), res, top=0.0, step=0.06)
    assert float(np.sum(top >= -1e-9)) * res * res == 0.0  # nothing of the stock top survives the roughing
    text = job.gcode()
    [change] = [line for line in text.splitlines() if line.startswith("M0")]
    assert "stock top" not in change.split(":")[0]
    assert "spoilboard" in change and "Z-15.000" in change
    assert "Z reference: set Z for every tool on the spoilboard beside the block, calling it Z-15.000" in text
    assert job.z_reference == "spoilboard" and job.stats()["z_reference"] == "spoilboard"


def test_a_margin_leaves_stock_top_to_set_every_tool_on(sunset):
    s = MillSettings(stock=(48, 48, 15), base=3, tool_radius=1.0, stepover=1.0, resolution=0.3, margin=4.0)
    job = plan_milling(sunset, s)
    assert job.size[:2] == pytest.approx((48 - 2 * (4 + 2), 48 - 2 * (4 + 2)))  # margin + the roughing ball
    assert job.offset == pytest.approx((6.0, 6.0)) and job.warnings == ()
    text = job.gcode()
    [change] = [line for line in text.splitlines() if line.startswith("M0")]
    assert "set Z0 for it on the untouched stock top in the 4 mm margin, e.g. at X2.000 Y24.000" in change
    moves = parse_gcode(text, s.safe_height)
    res = 0.1
    cut = simulate_cut(moves, (481, 481), res, top=0.0, step=0.06)
    assert cut[240, 20] == 0.0  # the touch-off point is never cut
    frame = np.ones(cut.shape, bool)
    frame[40:-40, 40:-40] = False
    assert (cut[frame] == 0.0).all()  # nor is any of the 4 mm frame
    assert (cut[60:-60, 60:-60] < 0).all()  # the model is
    assert job.z_reference == "stock top"
    assert dict(MillSettings(stock=(20, 20, 10), margin=8).validate())["margin"].startswith("8 mm on every side")


def plane_with_a_hole():
    y, x = np.mgrid[0:33, 0:33].astype(float)
    h = 0.1 * x * 10 + 0.05 * y * 10  # metres, 10 m apart: 0 .. 48 m, a plane
    holes = np.zeros(h.shape, bool)
    holes[10:20, 12:24] = True
    return Heightfield(np.where(holes, np.nan, h), spacing=10.0, nodata=holes), h


def test_nodata_is_refused_by_default_naming_the_cells():
    hf, _ = plane_with_a_hole()
    with pytest.raises(TerrainParameterError) as err:
        plan_milling(hf, MillSettings(stock=(40, 40, 12), base=2, tool_radius=1, resolution=0.5))
    assert err.value.name == "nodata" and "120 of the terrain's 1089 cells have no height" in str(err.value)
    assert "nodata='fill'" in str(err.value) and "nodata='skip'" in str(err.value)
    assert dict(MillSettings(nodata="zero").validate())["nodata"] == "expected one of refuse, fill, skip, got 'zero'"
    nan_only = Heightfield(np.where(np.eye(5, dtype=bool), np.nan, 1.0), spacing=10.0)  # NaN without a mask
    with pytest.raises(TerrainParameterError, match="5 of the terrain's 25 cells"):
        plan_milling(nan_only, MillSettings(stock=(40, 40, 12)))


def test_nodata_fill_mills_the_plane_over_the_hole_not_a_pit():
    hf, truth = plane_with_a_hole()
    s = MillSettings(stock=(40, 40, 12), base=2, tool_radius=1.0, stepover=0.5, resolution=0.25, nodata="fill")
    job, moves, _, cut = check_job(hf, s, 0.1)
    terrain = model_surface(Heightfield(truth, spacing=10.0), s, 0.1)  # the plane the hole interrupts
    assert gouge(cut, terrain) >= -1e-9
    hole = np.s_[int(10 * 1.25 / 0.1):int(19 * 1.25 / 0.1), int(12 * 1.25 / 0.1):int(23 * 1.25 / 0.1)]
    excess = cut - terrain
    elsewhere = excess[20:-20, 20:-20].copy()
    elsewhere[hole[0].start - 20:hole[0].stop - 20, hole[1].start - 20:hole[1].stop - 20] = np.nan
    assert float(np.max(excess[hole])) < 0.1  # the plane, milled as closely over the hole as elsewhere
    assert float(np.max(excess[hole])) <= float(np.nanmax(elsewhere)) + 1e-3
    assert any("120 no-data cells filled" in w for w in job.warnings)


def test_nodata_skip_leaves_the_stock_standing_over_the_hole():
    hf, truth = plane_with_a_hole()
    s = MillSettings(stock=(40, 40, 12), base=2, tool_radius=1.0, stepover=0.5, resolution=0.25, nodata="skip")
    job, moves, _, cut = check_job(hf, s, 0.1)
    terrain = model_surface(Heightfield(truth, spacing=10.0), s, 0.1)
    assert gouge(cut, terrain) >= -1e-9
    inner = np.s_[int(10 * 1.25 / 0.1) + 1:int(19 * 1.25 / 0.1), int(12 * 1.25 / 0.1) + 1:int(23 * 1.25 / 0.1)]
    assert (cut[inner] == 0.0).all()  # untouched stock top over the hole
    assert any("120 no-data cells skipped" in w for w in job.warnings)


def test_fill_nodata_is_the_membrane():
    from terrain.milling import fill_nodata

    rng = np.random.default_rng(4)
    h = rng.uniform(0, 10, (20, 30))
    holes = np.zeros(h.shape, bool)
    holes[5:12, 3:9] = True
    holes[0:3, 25:30] = True  # touching the grid's edge
    out = fill_nodata(np.where(holes, np.nan, h), holes)
    assert np.array_equal(out[~holes], h[~holes])
    p = np.pad(out, 1, mode="edge")  # edges reflect: the missing neighbour is the cell itself
    mean4 = (p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:]) / 4
    np.testing.assert_allclose(out[holes], mean4[holes], atol=1e-9)
    assert out[holes].min() >= h[~holes].min() and out[holes].max() <= h[~holes].max()


def test_cli_mill_nodata_and_margin(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain import command
    from terrain import write_heightfield

    hf, _ = plane_with_a_hole()
    src = tmp_path / "holey.exr"
    write_heightfield(src, hf)
    run = lambda *a: CliRunner().invoke(command, ["mill", str(src), *a, "--stock", "40,40,12", "--base", "2",
                                                   "-r", "1", "--resolution", "0.5", "--no-picture"])
    r = run(str(tmp_path / "a.nc"))
    assert r.exit_code == 2 and "120 of the terrain's 1089 cells have no height" in r.output
    assert "Traceback" not in r.output and not (tmp_path / "a.nc").exists()
    r = run(str(tmp_path / "b.nc"), "--nodata", "fill", "--margin", "3")
    assert r.exit_code == 0, r.output
    assert "warning: 120 no-data cells filled" in r.output
    text = (tmp_path / "b.nc").read_text()
    assert "untouched stock top in the 3 mm margin" in text and "(warning: 120 no-data cells filled" in text


@pytest.mark.parametrize("module", ["terrain.milling", "terrain.milling.compensation", "terrain.milling.model",
                                    "terrain.milling.plan"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
