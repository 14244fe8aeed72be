"""Bourke's data reduction, checked against a brute-force greedy and KD-tree distance checks."""
from __future__ import annotations

import time

import matplotlib.cbook
import numpy as np
import pytest
from scipy.spatial import ConvexHull, cKDTree

from terrain.errors import TerrainError
from terrain.heightfield import Heightfield
from terrain.points import SpotHeights
from terrain.reduction import thin, thin_adaptive


def jacksboro() -> Heightfield:
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    # Stored north row first; CONVENTIONS.md wants row 0 south. ~90 m (3 arc-second) posts.
    return Heightfield(dem["elevation"][::-1].astype(np.float32), spacing=90.0)


def clustered(n: int, seed: int) -> SpotHeights:
    """Dense clusters over a sparse background, with exact duplicates: the hard case for a filter."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 1000, (8, 2))
    a = centres[rng.integers(0, 8, n // 2)] + rng.normal(0, 15, (n // 2, 2))
    b = rng.uniform(0, 1000, (n - n // 2, 2))
    xy = np.vstack([a, b])
    xy[::50] = xy[1::50][: xy[::50].shape[0]]  # duplicates
    z = 0.1 * xy[:, 0] + 30 * np.sin(xy[:, 1] / 80)
    return SpotHeights.from_arrays(xy[:, 0], xy[:, 1], z)


def brute_greedy(xyz: np.ndarray, d: float, dz: float = np.inf, dmin: float = 0.0) -> np.ndarray:
    """The filter written the slow, obvious way: O(n · kept), no grid."""
    kept: list[int] = []
    for p in range(len(xyz)):
        if kept:
            k = np.asarray(kept)
            r2 = ((xyz[k, :2] - xyz[p, :2]) ** 2).sum(axis=1)
            near = (r2 < dmin * dmin) | ((r2 < d * d) & (np.abs(xyz[k, 2] - xyz[p, 2]) < dz))
            if near.any():
                continue
        kept.append(p)
    return np.asarray(kept, dtype=np.int64)


def assert_bourke_properties(pts: SpotHeights, r, d: float) -> None:
    kept = pts.xy[r.index]
    removed = np.setdiff1d(np.arange(len(pts)), r.index)
    tree = cKDTree(kept)
    if len(kept) > 1:
        dist, _ = tree.query(kept, k=2)
        assert dist[:, 1].min() >= d, "two kept points are closer than d"
    if removed.size:
        dist, _ = tree.query(pts.xy[removed])
        assert dist.max() < d, "a removed point has no kept point within d"


@pytest.mark.parametrize("d", [5.0, 20.0, 75.0])
def test_thin_matches_brute_force_greedy(d):
    pts = clustered(1500, seed=1)
    r = thin(pts, d)
    np.testing.assert_array_equal(r.index, brute_greedy(pts.xyz, d))
    assert_bourke_properties(pts, r, d)


@pytest.mark.parametrize("d", [3.0, 10.0, 40.0])
def test_thin_properties_on_many_points(d):
    pts = clustered(40_000, seed=2)
    r = thin(pts, d)
    assert 0 < r.n_kept < len(pts)
    assert_bourke_properties(pts, r, d)
    np.testing.assert_array_equal(r.points.xyz, pts.xyz[r.index])


def test_thin_real_dem_and_triangle_count():
    hf = jacksboro()
    pts = SpotHeights.sample(hf, 60_000, seed=3)  # scattered, so no collinear hull edges
    counts = []
    for d in (250.0, 750.0, 1500.0):
        r = thin(pts, d)
        assert_bourke_properties(pts, r, d)
        # Euler: a Delaunay triangulation of n points with h on the hull has 2n − 2 − h triangles.
        h = len(ConvexHull(r.points.xy).vertices)
        assert r.n_triangles == 2 * r.n_kept - 2 - h
        counts.append(r.n_triangles)
    assert counts[0] > counts[1] > counts[2] > 0


def test_order_changes_choice_not_guarantees():
    pts = clustered(5000, seed=4)
    order = np.arange(len(pts))[::-1]
    fwd, rev = thin(pts, 25.0), thin(pts, 25.0, order=order)
    assert not np.array_equal(fwd.index, rev.index)
    assert_bourke_properties(pts, rev, 25.0)
    np.testing.assert_array_equal(rev.index, np.sort(len(pts) - 1 - brute_greedy(pts.xyz[::-1], 25.0)))


def test_adaptive_matches_brute_force():
    pts = clustered(1500, seed=5)
    r = thin_adaptive(pts, 40.0, 5.0, min_distance=4.0)
    np.testing.assert_array_equal(r.index, brute_greedy(pts.xyz, 40.0, 5.0, 4.0))


def test_adaptive_guarantees_kdtree():
    pts = clustered(30_000, seed=6)
    d, dz, dmin = 30.0, 4.0, 3.0
    r = thin_adaptive(pts, d, dz, min_distance=dmin)
    kept = pts.xyz[r.index]
    tree = cKDTree(kept[:, :2])
    for p, q in tree.query_pairs(d, output_type="ndarray"):
        rr = np.hypot(*(kept[p, :2] - kept[q, :2]))
        assert rr >= dmin and (rr >= d or abs(kept[p, 2] - kept[q, 2]) >= dz)
    removed = np.setdiff1d(np.arange(len(pts)), r.index)
    for p, near in zip(removed, tree.query_ball_point(pts.xy[removed], d)):
        near = np.asarray(near, dtype=np.int64)
        rr = np.hypot(*(kept[near, :2] - pts.xy[p]).T)
        ok = (rr < dmin) | ((rr < d) & (np.abs(kept[near, 2] - pts.z[p]) < dz))
        assert ok.any()


def test_adaptive_keeps_more_where_height_varies():
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 1000, (50_000, 2))
    z = np.where(xy[:, 0] < 500, 0.0, 0.5 * (xy[:, 0] - 500))  # flat west half, 1:2 slope east half
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], z)
    plain = thin(pts, 40.0)
    adapt = thin_adaptive(pts, 40.0, height_tolerance=5.0)
    east = lambda r: int((r.points.x > 520).sum())
    west = lambda r: int((r.points.x < 480).sum())
    assert 0.8 < east(plain) / west(plain) < 1.25  # the plain filter is even
    assert east(adapt) > 3 * west(adapt)  # the adaptive one follows the relief
    # and on flat ground it is Bourke's filter exactly
    flat = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], np.zeros(len(xy)))
    np.testing.assert_array_equal(thin_adaptive(flat, 40.0, 5.0).index, thin(flat, 40.0).index)


def test_degenerate_and_bad_input():
    empty = SpotHeights(np.zeros((0, 3)))
    r = thin(empty, 1.0)
    assert (r.n_kept, r.n_triangles) == (0, 0)
    one = SpotHeights.from_arrays([1.0], [2.0], [3.0])
    assert thin(one, 1.0).n_kept == 1
    line = SpotHeights.from_arrays(np.arange(10.0), np.zeros(10), np.zeros(10))
    assert thin(line, 0.5).n_triangles == 0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(TerrainError, match="distance"):
            thin(line, bad)
    with pytest.raises(TerrainError, match="min_distance"):
        thin_adaptive(line, 1.0, 1.0, min_distance=2.0)
    with pytest.raises(TerrainError, match="permutation"):
        thin(line, 1.0, order=np.zeros(10, int))
    with pytest.raises(TerrainError, match="too small"):
        thin(SpotHeights.from_arrays([0, 1e12], [0, 1e12], [0, 0]), 1e-6)


def test_summary_names_the_figures():
    r = thin(clustered(2000, seed=8), 50.0)
    s = r.summary()
    assert f"2000 → {r.n_kept} points" in s and f"{r.n_triangles} triangles" in s


@pytest.mark.slow
def test_600k_points_in_seconds():
    rng = np.random.default_rng(9)
    xy = rng.uniform(0, 1, (600_000, 2)) * [42_000, 64_000]  # Bourke's survey: 42 km × 64 km
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], 300 * np.sin(xy[:, 0] / 4000))
    thin(SpotHeights(pts.xyz[:1000]), 1000.0)  # compile outside the timing
    t = time.perf_counter()
    r = thin(pts, 1000.0)
    assert time.perf_counter() - t < 5.0
    assert_bourke_properties(pts, r, 1000.0)


def test_cli_thin(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_thin import command
    from terrain.points import read_spot_heights, write_spot_heights

    pts = clustered(3000, seed=10)
    src = tmp_path / "pts.xyz"
    write_spot_heights(src, pts)
    runner = CliRunner()
    res = runner.invoke(command, [str(src), str(tmp_path / "kept.xyz"), "-d", "30"])
    assert res.exit_code == 0, res.output
    kept = read_spot_heights(tmp_path / "kept.xyz")
    r = thin(pts, 30.0)
    np.testing.assert_array_equal(kept.xyz, r.points.xyz)
    assert f"{r.n_triangles} triangles" in res.output
    res = runner.invoke(command, [str(src), str(tmp_path / "tin.obj"), "-d", "30", "--height-tolerance", "2"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tin.obj").read_text().count("\nf ") == thin_adaptive(pts, 30.0, 2.0).n_triangles
    res = runner.invoke(command, [str(tmp_path / "missing.xyz"), str(tmp_path / "o.xyz"), "-d", "1"])
    assert res.exit_code == 2 and "missing.xyz" in res.output and "Traceback" not in res.output
    res = runner.invoke(command, [str(src), str(tmp_path / "o.xyz"), "-d", "-1"])
    assert res.exit_code == 2 and "distance" in res.output
    assert not (tmp_path / "o.xyz").exists()


# -- properties over arbitrary inputs ---------------------------------------------------------
from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(-40, 40), st.integers(-40, 40), st.integers(0, 5)), max_size=120),
       st.sampled_from([0.5, 1.0, 3.0, 7.5, 100.0]), st.sampled_from([None, 0.5, 2.0]))
def test_thin_equals_brute_force_on_any_input(coords, d, dz):
    # Integer coordinates: many exact ties at distance d and duplicates, the edge cases of "closer than".
    xyz = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    pts = SpotHeights(xyz)
    if dz is None:
        got = thin(pts, d).index
        want = brute_greedy(xyz, d)
    else:
        got = thin_adaptive(pts, d, dz, min_distance=d / 4).index
        want = brute_greedy(xyz, d, dz, d / 4)
    np.testing.assert_array_equal(got, want)


# -- spot heights ------------------------------------------------------------------------------
def test_spot_heights_from_and_sampling_a_heightfield(tmp_path):
    y, x = np.mgrid[0:6, 0:9]
    hf = Heightfield((2.0 * x - 3.0 * y + 7).astype(np.float32), spacing=10.0, origin=(500.0, 100.0))
    pts = SpotHeights.from_heightfield(hf)
    assert len(pts) == 54 and pts.xyz[9 * 2 + 4].tolist() == [540.0, 120.0, 2 * 4 - 3 * 2 + 7]
    s = SpotHeights.sample(hf, 2000, seed=3)  # bilinear on a plane is the plane
    np.testing.assert_allclose(s.z, 7 + 2 * (s.x - 500) / 10 - 3 * (s.y - 100) / 10, atol=1e-9)
    assert s.bounds[0] >= 500 and s.bounds[2] <= 580 and s.bounds[3] <= 150
    masked = Heightfield(hf.heights, 10.0, nodata=(x > 4))
    assert len(SpotHeights.from_heightfield(masked)) == 6 * 5
    assert (SpotHeights.sample(masked, 500, seed=1).x <= 40).all()
    from terrain.points import read_spot_heights, write_spot_heights

    write_spot_heights(tmp_path / "p.xyz", s)
    np.testing.assert_array_equal(read_spot_heights(tmp_path / "p.xyz").xyz, s.xyz)
    with pytest.raises(TerrainError, match="nope.xyz"):
        read_spot_heights(tmp_path / "nope.xyz")
    with pytest.raises(TerrainError, match="not finite"):
        SpotHeights(np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(TerrainError, match=r"\(n, 3\)"):
        SpotHeights(np.zeros((4, 2)))
    assert not pts.xyz.flags.writeable  # frozen all the way down
