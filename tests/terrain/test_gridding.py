"""Gridding of spot heights, measured on analytic surfaces and on real terrain."""
from __future__ import annotations

from pathlib import Path

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from terrain import read_heightfield
from terrain.errors import TerrainError
from terrain.gridding import GRIDDING_METHODS, grid_geometry, grid_spot_heights
from terrain.heightfield import Heightfield
from terrain.points import SpotHeights

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


def grid_xy(hf: Heightfield):
    ny, nx = hf.shape
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    return hf.origin[0] + i * hf.spacing, hf.origin[1] + j * hf.spacing


def wave(x, y):
    return 20 * np.sin(x / 60) * np.cos(y / 45)


@pytest.mark.parametrize("method", sorted(GRIDDING_METHODS))
def test_plane_is_exact_and_rows_run_north(method):
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1, (3000, 2)) * [800, 500] + [350_000, 6_100_000]  # survey-sized coordinates
    plane = lambda x, y: 120.0 + 0.3 * (x - 350_000) - 0.7 * (y - 6_100_000)
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], plane(xy[:, 0], xy[:, 1]))
    hf = grid_spot_heights(pts, 10.0, method=method, origin=(350_000.0, 6_100_000.0))
    X, Y = grid_xy(hf)
    ok = ~hf.nodata
    # float32 storage of heights up to ~500 m: 5e-5 m; the interpolation itself is exact.
    np.testing.assert_allclose(hf.heights[ok], plane(X, Y)[ok], atol=1e-4)
    assert hf.heights[5, 3] == pytest.approx(plane(350_030.0, 6_100_050.0), abs=1e-4)  # heights[j, i]


def test_smooth_surface_accuracy():
    """20,000 random samples of a 20 m wave over 650 m (mean spacing ~4.6 m), gridded at 5 m.

    Measured on interior grid points (25 m from the edge): linear max 0.26 m, rms 0.035 m;
    Clough–Tocher max 0.037 m, rms 0.0037 m. The bounds below leave room for other seeds.
    """
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 650, (20_000, 2))
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], wave(xy[:, 0], xy[:, 1]))
    err = {}
    for method in ("linear", "cubic"):
        hf = grid_spot_heights(pts, 5.0, method=method, origin=(0.0, 0.0))
        X, Y = grid_xy(hf)
        inner = (X >= 25) & (X <= 625) & (Y >= 25) & (Y <= 625)
        e = np.abs(hf.heights - wave(X, Y))[inner]
        err[method] = (e.max(), np.sqrt((e ** 2).mean()))
    assert err["linear"][0] < 0.5 and err["linear"][1] < 0.06
    assert err["cubic"][0] < 0.08 and err["cubic"][1] < 0.008
    assert err["cubic"][1] < err["linear"][1] / 5  # the smooth method is the better one here


@pytest.mark.parametrize("method", sorted(GRIDDING_METHODS))
def test_nodata_exactly_outside_the_convex_hull(method):
    rng = np.random.default_rng(4)
    ang = rng.uniform(0, 2 * np.pi, 400)
    rad = 100 * np.sqrt(rng.uniform(0, 1, 400))
    x, y = 100 + rad * np.cos(ang), 100 + rad * np.sin(ang)
    pts = SpotHeights.from_arrays(x, y, wave(x, y))
    hf = grid_spot_heights(pts, 2.0, method=method, origin=(0.0, 0.0), shape=(101, 101))
    X, Y = grid_xy(hf)
    hull = ConvexHull(pts.xy)
    dist = (hull.equations[:, :2] @ np.stack([X.ravel(), Y.ravel()]) + hull.equations[:, 2:]).max(axis=0)
    dist = dist.reshape(X.shape)  # > 0 outside, < 0 inside, in metres from the nearest hull line
    clear = np.abs(dist) > 1e-6
    np.testing.assert_array_equal(hf.nodata[clear], (dist > 0)[clear])
    assert np.isnan(hf.heights[hf.nodata]).all() and np.isfinite(hf.heights[~hf.nodata]).all()
    assert hf.metadata["gridding"] == method


@pytest.mark.parametrize("method", sorted(GRIDDING_METHODS))
def test_spot_heights_on_grid_points_are_reproduced(method):
    rng = np.random.default_rng(5)
    ij = rng.integers(0, 60, (900, 2))
    ij = np.unique(np.vstack([ij, [[0, 0], [59, 0], [0, 59], [59, 59]]]), axis=0)
    z = rng.normal(0, 50, len(ij))
    pts = SpotHeights.from_arrays(ij[:, 0] * 3.0, ij[:, 1] * 3.0, z)
    hf = grid_spot_heights(pts, 3.0, method=method)
    assert hf.shape == (60, 60) and hf.nodata is None
    np.testing.assert_allclose(hf.heights[ij[:, 1], ij[:, 0]], z, atol=1e-4)


def test_real_terrain_sunset():
    """30,000 spot heights sampled off sunset.ter (257² at 30 m, −897..965 m), gridded back at 30 m.

    Measured: linear rms 8.2 m, cubic rms 6.5 m over the hull; 1,028 grid points outside it.
    """
    hf = read_heightfield(SUNSET)
    pts = SpotHeights.sample(hf, 30_000, seed=1)
    rms = {}
    for method in ("linear", "cubic"):
        g = grid_spot_heights(pts, hf.spacing, method=method, origin=hf.origin, shape=hf.shape)
        ok = ~g.nodata
        assert ok.mean() > 0.97
        rms[method] = float(np.sqrt(((g.heights - hf.heights)[ok] ** 2).mean()))
    assert rms["linear"] < 10.0 and rms["cubic"] < 8.0 and rms["cubic"] < rms["linear"]


def test_grid_geometry():
    # Bourke's gridding example: 650 m square at 65 m, and a 20-point grid of the same area.
    assert grid_geometry((0.0, 0.0, 650.0, 650.0), spacing=65.0) == (65.0, (0.0, 0.0), (11, 11))
    s, o, shape = grid_geometry((0.0, 0.0, 650.0, 650.0), shape=(21, 21))
    assert (s, shape) == (32.5, (21, 21))
    s, o, shape = grid_geometry((10.0, 20.0, 110.0, 70.0), shape=(11, 11))  # wider than tall
    assert (s, o) == (10.0, (10.0, 20.0))
    assert grid_geometry((0.0, 0.0, 99.0, 50.0), spacing=10.0)[2] == (6, 10)


def test_errors():
    tri = SpotHeights.from_arrays([0, 10, 0], [0, 0, 10], [0, 0, 0])
    with pytest.raises(TerrainError, match="unknown gridding method 'kriging'; known: cubic, linear"):
        grid_spot_heights(tri, 1.0, method="kriging")
    with pytest.raises(TerrainError, match="at least 3"):
        grid_spot_heights(SpotHeights.from_arrays([0, 1], [0, 1], [0, 0]), 1.0)
    with pytest.raises(TerrainError, match="one line"):
        grid_spot_heights(SpotHeights.from_arrays([0, 1, 2], [0, 1, 2], [0, 0, 0]), 0.5)
    with pytest.raises(TerrainError, match="spacing"):
        grid_spot_heights(tri, -1.0)
    with pytest.raises(TerrainError, match="spacing or its shape"):
        grid_spot_heights(tri)
    with pytest.raises(TerrainError, match="fewer than 2×2"):
        grid_spot_heights(tri, 100.0)


def test_cli_grid(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_grid import command
    from terrain.points import write_spot_heights

    rng = np.random.default_rng(11)
    xy = rng.uniform(0, 200, (2000, 2))
    src = tmp_path / "pts.xyz"
    write_spot_heights(src, SpotHeights.from_arrays(xy[:, 0], xy[:, 1], wave(xy[:, 0], xy[:, 1])))
    runner = CliRunner()
    out = tmp_path / "g.asc"
    res = runner.invoke(command, [str(src), str(out), "--size", "41x81", "-s", "5",
                                    "--origin", "0,0", "-m", "cubic"])
    assert res.exit_code == 0, res.output
    hf = read_heightfield(out)
    assert hf.shape == (81, 41) and hf.spacing == 5.0
    X, Y = grid_xy(hf)
    ok = ~hf.nodata
    assert np.abs(hf.heights - wave(X, Y))[ok].max() < 0.5
    assert np.all(hf.nodata[Y > 200.0]) and ok[Y < 150.0].mean() > 0.9  # the north half is beyond the points
    res = runner.invoke(command, [str(src), str(tmp_path / "h.asc"), "--size", "41by21"])
    assert res.exit_code == 2 and "COLSxROWS" in res.output
    res = runner.invoke(command, [str(src), str(tmp_path / "h.asc")])
    assert res.exit_code == 2 and "--spacing or --size" in res.output
    assert not (tmp_path / "h.asc").exists()


def test_spot_heights_source_from_a_job_spec_mapping(tmp_path):
    from jobs.schema import Builder
    from jobs.yamlsource import load_located
    from terrain.gridding import SpotHeightsSource, register
    from terrain.points import write_spot_heights

    rng = np.random.default_rng(12)
    xy = rng.uniform(0, 600, (4000, 2))
    write_spot_heights(tmp_path / "survey.xyz", SpotHeights.from_arrays(xy[:, 0], xy[:, 1], wave(xy[:, 0], xy[:, 1])))
    spec = tmp_path / "job.yaml"
    spec.write_text("points: {path: survey.xyz, spacing: 20, method: cubic, thin: 8}\n")
    b = Builder(load_located(spec.read_text(), str(spec)), str(tmp_path))
    src = b.build(SpotHeightsSource, load_located(spec.read_text(), str(spec)).data["points"], "terrain.points")
    assert not b.problems and src.path == str(tmp_path / "survey.xyz") and src.validate() == []
    hf = src.build()
    assert hf.spacing == 20.0 and hf.metadata["gridding"] == "cubic"
    X, Y = grid_xy(hf)
    ok = ~hf.nodata
    assert np.isfinite(hf.heights).all()  # no-data holds the floor height, not NaN
    assert np.abs(hf.heights - wave(X, Y))[ok].max() < 1.0
    assert SpotHeightsSource(path=str(tmp_path / "x.xyz"), spacing=-1, thin=0.0).validate() == [
        ("path", f"no such file: {tmp_path / 'x.xyz'}"), ("spacing", "must be positive (metres), got -1"),
        ("thin", "must be positive (metres), got 0.0")]
    registry: dict = {}
    register(registry)
    assert registry == {"points": SpotHeightsSource}


def test_gridding_runs_on_one_blas_thread_and_restores_the_pool():
    """450,000 points took 200 s on the busy 2-core machine with OpenBLAS's threads, 21 s on one.

    In a fresh process, so that SciPy's OpenBLAS is first loaded by the gridding itself (a limit set
    before a library is loaded does not reach it)."""
    code = """
import json, numpy as np
from threadpoolctl import threadpool_info
from terrain import gridding
from terrain.points import SpotHeights

def blas_threads():
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

seen = []
def linear_watching_threads(tri, z):  # a gridding method of our own, through the public registry
    seen.append(blas_threads())
    return gridding.GRIDDING_METHODS["linear"](tri, z)

gridding.GRIDDING_METHODS["watched"] = linear_watching_threads
xy = np.random.default_rng(3).uniform(0, 100, (2000, 2))
pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], np.sin(xy[:, 0] / 9) * xy[:, 1])
watched = gridding.grid_spot_heights(pts, 5.0, method="watched")
after = blas_threads()
plain = gridding.grid_spot_heights(pts, 5.0)
print(json.dumps({"seen": seen, "after": after, "same": bool(np.array_equal(watched.heights, plain.heights,
                                                                            equal_nan=True))}))
"""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=root,
                         env={**env, "PYTHONPATH": root})
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.splitlines()[-1])
    assert got["seen"] and got["seen"][0] and all(n == 1 for n in got["seen"][0]), got
    assert got["same"]
    if os.cpu_count() > 1:
        assert max(got["after"]) > 1, got  # the pool is given back afterwards
