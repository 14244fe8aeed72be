"""Delaunay TINs: Triangle against Qhull, the empty-circumcircle property, Euler and area checks."""
from __future__ import annotations

import matplotlib.cbook
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from terrain.errors import TerrainError
from terrain.heightfield import Heightfield
from terrain.points import SpotHeights
from terrain.tin import DELAUNAY_ENGINES, delaunay_triangles, triangulate


def jacksboro() -> Heightfield:
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    return Heightfield(dem["elevation"][::-1].astype(np.float32), spacing=90.0)


def canonical(tris: np.ndarray) -> np.ndarray:
    t = np.sort(tris, axis=1)
    return t[np.lexsort(t.T[::-1])]


def signed_area2(xy, tris):
    a, b, c = xy[tris[:, 0]], xy[tris[:, 1]], xy[tris[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def test_engines_agree_on_points_in_general_position():
    xy = np.random.default_rng(0).uniform(0, 5000, (20_000, 2))
    tri = delaunay_triangles(xy, "triangle")
    qh = delaunay_triangles(xy, "qhull")
    np.testing.assert_array_equal(canonical(tri), canonical(qh))


@pytest.mark.parametrize("engine", sorted(DELAUNAY_ENGINES))
def test_empty_circumcircle_and_orientation(engine):
    xy = np.random.default_rng(1).normal(0, 100, (300, 2))
    tris = delaunay_triangles(xy, engine)
    assert (signed_area2(xy, tris) > 0).all(), "triangles must be counter-clockwise seen from above"
    # In-circle determinant, brute force over every point: no point strictly inside any circumcircle.
    a, b, c = (xy[tris[:, k]][:, None, :] - xy[None, :, :] for k in range(3))
    lift = lambda v: (v ** 2).sum(-1)
    det = (a[..., 0] * (b[..., 1] * lift(c) - lift(b) * c[..., 1])
           - a[..., 1] * (b[..., 0] * lift(c) - lift(b) * c[..., 0])
           + lift(a) * (b[..., 0] * c[..., 1] - b[..., 1] * c[..., 0]))
    scale = np.abs(xy).max() ** 4
    assert det.max() <= 1e-9 * scale


@pytest.mark.parametrize("engine", sorted(DELAUNAY_ENGINES))
def test_euler_count_and_hull_area(engine):
    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 1, (5000, 2)) * [42_000, 64_000]
    pts = SpotHeights.from_arrays(xy[:, 0], xy[:, 1], rng.normal(0, 10, 5000))
    tin = triangulate(pts, engine)
    hull = ConvexHull(xy)
    assert tin.n_triangles == 2 * len(pts) - 2 - len(hull.vertices)
    assert tin.area() == pytest.approx(hull.volume, rel=1e-12)  # a 2-D hull's "volume" is its area


def test_grid_of_the_real_dem():
    hf = jacksboro()
    pts = SpotHeights.from_heightfield(hf)
    tin = triangulate(pts)
    ny, nx = hf.shape
    assert tin.n_triangles == 2 * (ny - 1) * (nx - 1)  # every cell of a square grid gives two
    xmin, ymin, xmax, ymax = hf.extent
    assert tin.area() == pytest.approx((xmax - xmin) * (ymax - ymin), rel=1e-12)
    mesh = tin.to_mesh()
    assert mesh.n_faces == tin.n_triangles
    np.testing.assert_array_equal(mesh.vertices, pts.xyz)
    assert (mesh.face_normals()[:, 2] > 0).all()


def test_degenerate_inputs():
    assert delaunay_triangles(np.zeros((0, 2))).shape == (0, 3)
    assert delaunay_triangles(np.array([[0.0, 0.0], [1.0, 1.0]])).shape == (0, 3)
    line = np.column_stack([np.arange(10.0), 2 * np.arange(10.0)])
    for engine in DELAUNAY_ENGINES:
        assert delaunay_triangles(line, engine).shape == (0, 3)
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [1, 1], [0.5, 0.4]], float)  # a duplicate
    tris = delaunay_triangles(square)
    assert tris.shape == (4, 3)
    assert np.isin(2, tris) != np.isin(4, tris)  # the twin of (1, 1) is used once, not twice


def test_bad_input():
    with pytest.raises(TerrainError, match="unknown Delaunay engine 'cgal'; known: qhull, triangle"):
        delaunay_triangles(np.zeros((3, 2)), "cgal")
    with pytest.raises(TerrainError, match=r"\(n, 2\)"):
        delaunay_triangles(np.zeros((3, 3)))
