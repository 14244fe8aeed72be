"""Virtual-pipe hydraulic erosion: mass and water budgets, flow physics on analytic surfaces, determinism, spec."""
from __future__ import annotations

import pickle

import numba
import numpy as np
import pytest

import terrain
from terrain import Heightfield, TerrainError
from terrain.erosion import ErosionError
from terrain.pipe_erosion import PipeErosion, auto_dt, pipe_erosion, pipe_erosion_state


def hills(n=72, m=60, seed=0):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:m, 0:n].astype(float)
    return np.sin(x / 9) * np.cos(y / 7) * 120 + 200 + rng.random((m, n)) * 10


def test_closed_boundary_conserves_terrain_plus_sediment_and_water():
    h = hills()
    st = pipe_erosion_state(h, steps=300, spacing=30.0, boundary="closed", rain=0.003, capacity=0.02)
    rep = st.report
    assert rep.method == "pipe" and rep.steps == 300 and rep.outflow == 0.0 and st.water_outflow == 0.0
    assert np.abs(st.heights - h).max() > 1.0  # it did erode
    assert abs(rep.relative_drift) < 1e-9  # float64 work: rounding only
    assert rep.volume_after == pytest.approx(rep.volume_before, rel=1e-9)
    # the water budget closes: rain = evaporated + what is left (nothing flowed out)
    assert st.rain == pytest.approx(300 * st.dt * 0.003 * h.size * 900.0, rel=1e-12)
    assert abs(st.water_drift) < 1e-9 * st.rain
    assert st.evaporated > 0.0 and st.water_left > 0.0


def test_rain_on_a_flat_closed_basin_just_piles_up():
    st = pipe_erosion_state(np.full((12, 10), 5.0), steps=50, dt=0.2, spacing=2.0, rain=0.01, evaporate=0.0,
                            boundary="closed")
    np.testing.assert_allclose(st.water, 50 * 0.2 * 0.01, rtol=1e-12)
    assert not st.velocity.any() and (st.heights == 5.0).all() and st.report.drift == 0.0


def test_water_never_goes_negative_with_large_steps_and_variable_rain():
    h = hills(seed=2) * 3.0  # steep: most cells drain completely every step, where K must cut the fluxes
    dt = 2.0 * auto_dt(10.0)
    st = pipe_erosion_state(h, steps=200, dt=dt, spacing=10.0, rain=0.01, rain_variation=1.0, seed=4,
                            evaporate=0.05, boundary="open")
    assert st.min_water >= -1e-12 * st.water.max()  # only rounding of a cell drained to exactly nothing
    assert (st.water >= 0.0).all() and np.isfinite(st.heights).all()
    assert abs(st.water_drift) < 1e-9 * st.rain
    assert abs(st.report.relative_drift) < 1e-9


def test_rain_on_a_tilted_plane_runs_downhill_and_carries_what_it_erodes_off_the_low_edge():
    ny, nx, l = 80, 24, 10.0
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    h = y * l * 0.1  # rises by 10 % towards +y (north): water runs to row 0
    st = pipe_erosion_state(h, steps=1200, spacing=l, rain=0.002, capacity=0.05, boundary="open")
    u, v = st.velocity
    core = np.s_[5:-5, 5:-5]
    assert v[core].mean() < -1.0 and np.abs(u[core]).mean() < 0.01 * np.abs(v[core]).mean()
    assert st.water_outflow > 0.0 and st.report.outflow > 0.0  # water and sediment leave at the low edge
    speed = np.hypot(u, v)
    eroded = h - st.heights
    lower, upper = np.s_[8:30, 5:-5], np.s_[50:72, 5:-5]  # away from both ends' edge effects
    # water gathers downhill: deeper, faster (Chézy: v ~ sqrt(depth)), more discharge, more erosion
    assert st.water[lower].mean() > 1.3 * st.water[upper].mean()
    assert speed[lower].mean() > 1.02 * speed[upper].mean()
    assert (speed * st.water)[lower].mean() > 1.3 * (speed * st.water)[upper].mean()
    assert eroded[lower].mean() > 0.0 and eroded[upper].mean() > 0.0
    # the sediment goes with the water (flux form, the default): what leaves the low edge is what was eroded,
    # and the upper slope, where no sediment comes from further up, only loses material
    assert st.report.outflow == pytest.approx(eroded.sum() * l * l, rel=1e-9)
    assert (eroded[60:75, 5:-5] > 0).all()
    assert abs(st.report.relative_drift) < 1e-9 and st.mass_correction < 1e-9 * st.report.outflow
    # Mei et al.'s semi-Lagrangian transport leans on the global mass fixer, which moves more than the erosion
    # displaces and lays sediment onto that upper slope (why it is not the default)
    sl = pipe_erosion_state(h, steps=1200, spacing=l, rain=0.002, capacity=0.05, boundary="open",
                            advection="semi-lagrangian")
    sl_eroded = h - sl.heights
    assert sl.mass_correction > np.abs(sl_eroded).sum() * l * l
    assert sl_eroded[60:75, 5:-5].mean() < 0.0
    # without friction (Mei et al.'s pipes) the sheet accelerates until every cell drains each step: v = l / dt
    mei = pipe_erosion_state(h, steps=300, spacing=l, rain=0.002, capacity=0.0, friction=0.0)
    assert np.hypot(*mei.velocity)[core].mean() == pytest.approx(l / mei.dt, rel=1e-3)


def test_steady_sheet_flow_matches_the_rain_balance_and_chezy():
    """Analytic truth for steady rain on a plane: unit discharge = rain × upslope length, v = sqrt(g·d·S / c_f)."""
    ny, nx, l, slope, rain, cf = 40, 16, 10.0, 0.1, 0.002, 0.01
    y, _ = np.mgrid[0:ny, 0:nx].astype(float)
    st = pipe_erosion_state(y * l * slope, steps=1500, spacing=l, rain=rain, capacity=0.0, evaporate=0.0,
                            friction=cf, boundary="open")
    assert np.array_equal(st.heights, y * l * slope)  # no capacity, no erosion
    j = np.arange(ny - 14, ny - 3)  # rows 3..14 cells below the top edge, middle columns
    depth = st.water[j, 6:10].mean(1)
    speed = -st.velocity[1][j, 6:10].mean(1)
    upslope = (ny - 1 - j + 0.5) * l  # the cell's own half plus every cell above it
    np.testing.assert_allclose(speed * depth, rain * upslope, rtol=0.015)
    np.testing.assert_allclose(speed, np.sqrt(9.81 * depth * slope / cf), rtol=0.025)
    assert (np.diff(speed) < 0).all()  # deeper downhill, so faster downhill


def test_a_closed_bowl_keeps_its_water_and_sediment():
    y, x = np.mgrid[0:48, 0:48].astype(float)
    h = ((x - 23.5) ** 2 + (y - 23.5) ** 2) * 0.2
    st = pipe_erosion_state(h, steps=400, spacing=5.0, rain=0.002, rain_steps=200, capacity=0.05,
                            boundary="closed")
    assert st.report.outflow == 0.0 and st.water_outflow == 0.0
    assert abs(st.report.relative_drift) < 1e-9 and abs(st.water_drift) < 1e-9 * st.rain
    assert st.water[20:28, 20:28].mean() > 10 * st.water[:6].mean()  # the water pooled in the bottom
    assert st.heights[21:27, 21:27].mean() > h[21:27, 21:27].mean()  # and the sediment settled there
    # the same bowl with open edges: rain on the rim drains off, so something leaves
    op = pipe_erosion_state(h, steps=100, spacing=5.0, rain=0.002, capacity=0.05, boundary="open")
    assert op.water_outflow > 0.0


def test_seeded_and_the_same_on_one_or_two_threads(monkeypatch):
    import importlib

    pipe = importlib.import_module("terrain.pipe_erosion")
    h = hills(40, 36, seed=5)
    kw = dict(steps=60, spacing=20.0, rain=0.004, rain_variation=0.8, capacity=0.05)
    a = pipe_erosion_state(h, seed=3, **kw)
    b = pipe_erosion_state(h, seed=3, **kw)
    c = pipe_erosion_state(h, seed=4, **kw)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert a.report == b.report and not np.array_equal(a.heights, c.heights)
    assert h.size < pipe._PARALLEL_CELLS  # that was the one-thread kernel; now the threaded one
    monkeypatch.setattr(pipe, "_PARALLEL_CELLS", 0)
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba runs on one thread here")
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = pipe_erosion_state(h, seed=3, **kw)
        numba.set_num_threads(2)
        two = pipe_erosion_state(h, seed=3, **kw)
    finally:
        numba.set_num_threads(before)
    for name in ("heights", "water", "sediment", "velocity"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
        np.testing.assert_array_equal(getattr(one, name), getattr(a, name))
    assert one.report == two.report == a.report


def test_without_the_mass_fixer_the_drift_is_reported_not_hidden():
    h = hills(40, 36, seed=6)
    fixed = pipe_erosion_state(h, steps=100, spacing=20.0, rain=0.004, capacity=0.05, boundary="closed",
                               advection="semi-lagrangian")
    raw = pipe_erosion_state(h, steps=100, spacing=20.0, rain=0.004, capacity=0.05, boundary="closed",
                             conserve=False, advection="semi-lagrangian")
    assert fixed.mass_correction > 0.0 and raw.mass_correction == 0.0
    r = raw.report
    assert r.drift != 0.0 and r.volume_after + r.outflow - r.drift == pytest.approx(r.volume_before, rel=1e-12)
    assert abs(fixed.report.drift) < 1e-6 * abs(r.drift)
    # sediment carried with the pipes' water needs no fixer: conservative by construction
    flux = pipe_erosion_state(h, steps=100, spacing=20.0, rain=0.004, capacity=0.05, boundary="closed",
                              conserve=False, advection="flux")
    assert abs(flux.report.relative_drift) < 1e-12 and (flux.sediment >= 0.0).all()
    assert np.abs(flux.heights - h).max() > 0.1
    opened = pipe_erosion_state(h, steps=100, spacing=20.0, rain=0.004, capacity=0.05, conserve=False,
                                advection="flux")
    assert opened.report.outflow > 0.0 and abs(opened.report.relative_drift) < 1e-12
    # the flux form is the default, in the library and in the job spec
    default = pipe_erosion_state(h, steps=100, spacing=20.0, rain=0.004, capacity=0.05, boundary="closed")
    np.testing.assert_array_equal(default.heights, flux.heights)
    assert default.mass_correction < 1e-12 * np.abs(default.heights - h).sum() * 400.0
    assert PipeErosion().advection == "flux"


def test_bad_parameters_name_the_field():
    z = np.zeros((8, 8))
    cases = [(dict(erode=5.0, dt=1.0), "erode"), (dict(boundary="leaky"), "boundary"), (dict(rain=-1.0), "rain"),
             (dict(steps=1.5), "steps"), (dict(min_tilt=90.0), "min_tilt"), (dict(rain_variation=2.0),
                                                                            "rain_variation"),
             (dict(dt=0.0), "dt"), (dict(seed=-1), "seed"), (dict(advection="upwind"), "advection"),
             (dict(evaporate=1.0, dt=2.0), "evaporate")]
    for kw, name in cases:
        with pytest.raises(ErosionError) as err:
            pipe_erosion(z, **kw)
        assert err.value.parameter == name and isinstance(err.value, TerrainError)
        assert str(err.value).startswith(name + ":")
    again = pickle.loads(pickle.dumps(err.value))
    assert again.parameter == "evaporate" and str(again) == str(err.value)
    with pytest.raises(ErosionError, match="heights"):
        pipe_erosion(np.array([[0.0, np.nan], [1.0, 2.0]]))
    assert PipeErosion().validate() == []
    assert PipeErosion(boundary="leaky").validate()[0][0] == "boundary"
    assert PipeErosion(advection="upwind").validate()[0][0] == "advection"
    assert PipeErosion(deposit=3.0, dt=0.5).validate()[0][0] == "deposit"
    assert PipeErosion(deposit=3.0).validate() == []  # the automatic dt is only known with the spacing


def test_the_spec_step_is_registered_parses_and_applies(tmp_path):
    from farm.renderers import RENDERERS
    from jobs.spec import parse_spec

    assert terrain.ERODERS["pipe"] is PipeErosion and terrain.PipeErosion is PipeErosion
    text = """
name: rain
output: out
frames: 1
terrain:
  fbm: {size: 65}
  erode: {pipe: {steps: 40, rain: 0.003, rain_variation: 0.5, seed: 2, boundary: closed}}
camera:
  keyframes:
    - {frame: 1, position: [300, 100, 900], heading: 40, pitch: -30, fov: 70}
view:
  mono: {width: 32, height: 18}
render:
  engine: builtin
  format: png
"""
    spec = parse_spec(text, str(tmp_path / "rain.yaml"), RENDERERS)
    [(name, step)] = spec.terrain.erode
    assert name == "pipe" and step == PipeErosion(steps=40, rain=0.003, rain_variation=0.5, seed=2,
                                                  boundary="closed")
    hf = spec.terrain.source.build()
    out = step.apply(hf)
    assert isinstance(out, Heightfield) and out.spacing == hf.spacing and out.shape == hf.shape
    [rec] = out.metadata["erosion"]
    assert rec["method"] == "pipe" and rec["outflow"] == 0.0 and abs(rec["relative_drift"]) < 1e-6
    assert rec["rain"] > 0.0 and abs(rec["rain"] - rec["evaporated"] - rec["water_left"]) < 1e-6 * rec["rain"]
    bad = text.replace("boundary: closed", "boundary: leaky")
    with pytest.raises(Exception, match="boundary"):
        parse_spec(bad, str(tmp_path / "rain.yaml"), RENDERERS)


def test_docstring_examples():
    import doctest
    import importlib

    mod = importlib.import_module("terrain.pipe_erosion")  # the attribute terrain.pipe_erosion is the function
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
