"""CNC milling: gouge-free toolpaths checked by simulating the G-code on a finer grid than it was planned on."""
from __future__ import annotations

import re

import matplotlib.cbook
import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from projections.imageio import read_image
from terrain import Heightfield, TerrainParameterError, read_heightfield
from terrain.milling import MillSettings, plan_milling, render_toolpath, simulate_cut, tool_tip_surface, write_gcode

SUNSET = "/work/shared/samples/ter/sunset.ter"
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
    """The terrain as the model's surface in G-code Z, sampled independently (RegularGridInterpolator)."""
    ny, nx = hf.shape
    scale = min(s.stock[0] / ((nx - 1) * hf.spacing), s.stock[1] / ((ny - 1) * hf.spacing))
    mx, my = (nx - 1) * hf.spacing * scale, (ny - 1) * hf.spacing * scale
    xs = np.arange(0, mx + 1e-9, res)
    ys = np.arange(0, my + 1e-9, res)
    f = RegularGridInterpolator((np.arange(ny) * hf.spacing * scale, np.arange(nx) * hf.spacing * scale), hf.heights.astype(np.float64))
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    h = f(np.column_stack([yy.ravel(), xx.ravel()])).reshape(yy.shape)
    lo = float(hf.heights.min())
    return s.base + (h - lo) * scale * s.exaggeration - s.stock[2]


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
    gouge = float(np.min(cut - terrain))
    assert gouge >= -1e-9, f"cut {-gouge:.4f} mm below the terrain"
    excess = cut - terrain
    assert np.median(excess) < 0.4  # and it does cut close to the surface (steep: 10 mm relief in 40 mm)
    assert np.all(cut < 0)  # the whole top of the block was milled
    assert job.size == pytest.approx((40, 40, (sunset.height_range()[1] - sunset.height_range()[0]) * 40 / 7680), abs=1e-6)


def test_jacksboro_dem_cut_never_below_terrain():
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))["elevation"]
    assert dem.shape == (344, 403) and dem.dtype == np.int16
    hf = Heightfield(dem[::-1].astype(np.float32), spacing=90.0)
    s = MillSettings(stock=(50, 45, 12), exaggeration=3.0, base=2, tool_radius=0.8, rough_tool_radius=1.5, stepover=0.4, resolution=0.2)
    job, moves, terrain, cut = check_job(hf, s, 0.07)
    assert float(np.min(cut - terrain)) >= -1e-9
    assert np.median(cut - terrain) < 0.4


def test_roughing_leaves_the_allowance():
    yy, xx = np.mgrid[0:33, 0:33]
    hill = Heightfield(120.0 * np.exp(-((xx - 16.0) ** 2 + (yy - 12.0) ** 2) / 60.0), spacing=10.0)
    s = MillSettings(stock=(32, 32, 20), base=2, tool_radius=1.0, stepover=0.5, allowance=0.8, stepdown=4, resolution=0.25)
    job = plan_milling(hill, s)
    rough = [(p.tool_radius, c) for p in job.passes if p.name == "roughing" for c in p.cuts]
    terrain = model_surface(hill, s, 0.1)
    cut = simulate_cut(rough, terrain.shape, 0.1, top=0.0, step=0.05)
    assert float(np.min(cut - terrain)) >= 0.8 - 1e-6
    layers = sorted({round(float(c[:, 2].min()), 3) for _, c in rough})
    assert len(layers) >= 3  # cut in several step-downs
    _, _, terrain, cut = check_job(hill, s, 0.1)
    assert float(np.min(cut - terrain)) >= -1e-9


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
    from terrain.milling import _raster, _sample_surface

    s = MillSettings(stock=(40, 40, 15), base=3, tool_radius=1.0, stepover=0.5, resolution=0.25, roughing=False)
    surface, _, _, res, _, _ = _sample_surface(sunset, s)
    naive = _raster(tool_tip_surface(surface, 1.0, res), res, 2)
    terrain = model_surface(sunset, s, 0.07)
    cut = simulate_cut([(1.0, c) for c in naive], terrain.shape, 0.07, top=0.0, step=0.04)
    assert float(np.min(cut - terrain)) < -0.05
