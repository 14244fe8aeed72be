"""Regular-grid meshes, levels of detail and the OBJ / PLY / binary STL writers, read back independently."""
from __future__ import annotations

from pathlib import Path

import os
import struct

import matplotlib.cbook
import numpy as np
import pytest

from terrain import read_heightfield
from terrain.errors import TerrainError
from terrain.heightfield import Heightfield
from terrain.mesh import Mesh, grid_mesh, pyramid, write_mesh

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


def jacksboro() -> Heightfield:
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    return Heightfield(dem["elevation"][::-1].astype(np.float32), spacing=90.0, origin=(1000.0, -500.0))


# -- independent readers -------------------------------------------------------------------
def read_obj(path):
    verts, faces = [], []
    with open(path) as fh:
        for line in fh:
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if parts[0] == "v":
                verts.append([float(p) for p in parts[1:4]])
            elif parts[0] == "f":
                faces.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
            else:
                raise AssertionError(f"unexpected OBJ line {line!r}")
    return np.array(verts), np.array(faces)


def read_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply" and header[1] == "format binary_little_endian 1.0"
    nv = int(next(l for l in header if l.startswith("element vertex")).split()[-1])
    nf = int(next(l for l in header if l.startswith("element face")).split()[-1])
    assert "property list uchar int vertex_indices" in header
    verts = np.frombuffer(data, "<f4", nv * 3, end).reshape(nv, 3)
    rec = np.frombuffer(data, np.dtype([("n", "u1"), ("v", "<i4", 3)]), nf, end + nv * 12)
    assert (rec["n"] == 3).all() and len(data) == end + nv * 12 + nf * 13
    return verts, rec["v"]


def read_stl(path):
    data = open(path, "rb").read()
    assert not data[:80].lstrip().lower().startswith(b"solid")  # would read as ASCII STL
    (n,) = struct.unpack("<I", data[80:84])
    assert len(data) == 84 + 50 * n, "binary STL size must be 84 + 50 · count"
    normals, tris = [], []
    for k in range(n):
        vals = struct.unpack("<12fH", data[84 + 50 * k: 134 + 50 * k])
        normals.append(vals[:3])
        tris.append(np.reshape(vals[3:12], (3, 3)))
        assert vals[12] == 0
    return np.array(normals), np.array(tris)


# -- meshes ----------------------------------------------------------------------------------
@pytest.mark.parametrize("split", [2, 4])
def test_triangle_counts_and_positions(split):
    hf = jacksboro()
    ny, nx = hf.shape
    m = grid_mesh(hf, split)
    assert m.n_faces == split * (ny - 1) * (nx - 1)
    assert m.n_vertices == nx * ny + (split == 4) * (nx - 1) * (ny - 1)
    j, i = 17, 203
    np.testing.assert_array_equal(m.vertices[j * nx + i], [1000.0 + i * 90.0, -500.0 + j * 90.0, hf.heights[j, i]])
    assert (m.face_normals()[:, 2] > 0).all(), "faces must be counter-clockwise seen from above"
    if split == 4:
        h = hf.heights.astype(np.float64)
        centre = m.vertices[nx * ny + j * (nx - 1) + i]
        assert centre[2] == pytest.approx((h[j, i] + h[j, i + 1] + h[j + 1, i] + h[j + 1, i + 1]) / 4)
        assert centre[:2].tolist() == [1000.0 + (i + 0.5) * 90.0, -500.0 + (j + 0.5) * 90.0]


@pytest.mark.parametrize("split", [2, 4])
def test_mesh_is_a_consistent_manifold_covering_the_grid(split):
    hf = Heightfield(np.random.default_rng(0).normal(0, 5, (9, 12)).astype(np.float32), spacing=2.0)
    m = grid_mesh(hf, split)
    a, b, c = (m.vertices[m.faces[:, k], :2] for k in range(3))
    area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    assert area.min() > 0 and area.sum() == pytest.approx(22.0 * 16.0)  # plan area of the grid
    edges = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == len(edges), "an edge is used twice in the same direction"
    undirected, counts = np.unique(np.sort(edges, axis=1), axis=0, return_counts=True)
    assert counts.max() == 2
    boundary = undirected[counts == 1]
    assert len(boundary) == 2 * (11 + 8)  # only the grid's rim is open


def test_nodata_cells_are_left_out():
    h = np.arange(20, dtype=np.float32).reshape(4, 5)
    mask = np.zeros((4, 5), bool)
    mask[0, 0] = True  # removes one cell
    mask[2, 2] = True  # removes four cells
    h[mask] = np.nan
    for split in (2, 4):
        m = grid_mesh(Heightfield(h, 1.0, nodata=mask), split)
        assert m.n_faces == split * (12 - 5)
        assert np.isfinite(m.vertices).all() and m.faces.max() < m.n_vertices
        assert not np.any(np.all(m.vertices[:, :2] == [0.0, 0.0], axis=1))  # the no-data corner is gone


# -- writers --------------------------------------------------------------------------------
@pytest.mark.parametrize("split", [2, 4])
def test_obj_ply_stl_round_trip_with_exaggeration(tmp_path, split):
    hf = read_heightfield(SUNSET)
    small = Heightfield(hf.heights[:33, :40], hf.spacing, hf.origin)
    m = grid_mesh(small, split)
    expect = m.vertices * [1.0, 1.0, 2.5]
    write_mesh(tmp_path / "t.obj", m, exaggeration=2.5)
    write_mesh(tmp_path / "t.ply", m, exaggeration=2.5)
    write_mesh(tmp_path / "t.stl", m, exaggeration=2.5)
    v, f = read_obj(tmp_path / "t.obj")
    np.testing.assert_allclose(v, expect, rtol=1e-11, atol=1e-9)
    np.testing.assert_array_equal(f, m.faces)
    # heights × exaggeration, checked against the heightfield itself
    np.testing.assert_allclose(v[: 33 * 40, 2], small.heights.ravel().astype(np.float64) * 2.5, rtol=1e-11)
    v, f = read_ply(tmp_path / "t.ply")
    np.testing.assert_array_equal(v, expect.astype(np.float32))
    np.testing.assert_array_equal(f, m.faces)
    normals, tris = read_stl(tmp_path / "t.stl")
    np.testing.assert_array_equal(tris, expect[m.faces].astype(np.float32))
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    cross /= np.linalg.norm(cross, axis=1, keepdims=True)
    np.testing.assert_allclose(normals, cross, atol=1e-5)
    assert (normals[:, 2] > 0).all()


def test_full_sunset_stl_size(tmp_path):
    m = grid_mesh(read_heightfield(SUNSET))
    assert m.n_faces == 2 * 256 * 256
    write_mesh(tmp_path / "s.stl", m, exaggeration=2.0)
    data = open(tmp_path / "s.stl", "rb").read(84)
    assert struct.unpack("<I", data[80:84])[0] == 131072
    assert os.path.getsize(tmp_path / "s.stl") == 84 + 50 * 131072


def test_writes_are_atomic_and_errors_clear(tmp_path):
    target = tmp_path / "keep.obj"
    target.write_text("old")
    bad = Mesh(np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]]))
    with pytest.raises(TerrainError, match="non-finite"):
        write_mesh(target, bad)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["keep.obj"]
    with pytest.raises(TerrainError, match=r"unknown mesh format '.dae'; known: .obj, .ply, .stl"):
        write_mesh(tmp_path / "x.dae", bad)
    with pytest.raises(TerrainError, match="outside"):
        Mesh(np.zeros((3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(TerrainError, match="split"):
        grid_mesh(Heightfield(np.zeros((2, 2), np.float32)), 3)


# -- levels of detail ------------------------------------------------------------------------
def test_pyramid_levels_nest():
    hf = read_heightfield(SUNSET)
    levels = pyramid(hf)
    assert [p.shape for p in levels] == [(n, n) for n in (257, 129, 65, 33, 17, 9, 5, 3, 2)]
    for k, p in enumerate(levels):
        assert p.spacing == hf.spacing * 2 ** k and p.origin == hf.origin and p.extent == hf.extent
        np.testing.assert_array_equal(p.heights, hf.heights[:: 2 ** k, :: 2 ** k])
    faces = [grid_mesh(p).n_faces for p in levels[:4]]
    assert faces == [131072, 32768, 8192, 2048]  # a quarter per level


def test_pyramid_smooth_and_odd_sizes():
    hf = jacksboro()
    coarse = pyramid(hf, 3)
    assert [p.shape for p in coarse] == [(344, 403), (172, 202), (86, 101)]
    assert coarse[2].spacing == 360.0
    const = Heightfield(np.full((17, 17), 7.0, np.float32), 1.0)
    for p in pyramid(const, smooth=True):
        np.testing.assert_array_equal(p.heights, 7.0)
    y, x = np.mgrid[0:33, 0:33]
    plane = Heightfield((3 * x - 2 * y).astype(np.float32), 1.0)
    sm = pyramid(plane, 2, smooth=True)[1]
    np.testing.assert_allclose(sm.heights[1:-1, 1:-1], plane.heights[2:-2:2, 2:-2:2], atol=1e-5)
    noisy = Heightfield(np.random.default_rng(1).normal(0, 1, (65, 65)).astype(np.float32), 1.0)
    assert pyramid(noisy, 2, smooth=True)[1].heights.std() < 0.7 * pyramid(noisy, 2)[1].heights.std()
    with pytest.raises(TerrainError, match="halves only"):
        pyramid(Heightfield(np.zeros((5, 5), np.float32)), 5)


# -- command line -----------------------------------------------------------------------------
def test_cli_mesh_lod_and_errors(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_mesh import command

    runner = CliRunner()
    out = tmp_path / "s.stl"
    res = runner.invoke(command, [SUNSET, str(out), "-z", "2", "--lod", "3", "--split", "4"])
    assert res.exit_code == 0, res.output
    for k, cells in enumerate((256, 128, 64)):
        path = tmp_path / f"s_lod{k}.stl"
        assert os.path.getsize(path) == 84 + 50 * 4 * cells * cells
        assert f"{4 * cells * cells} triangles" in res.output
    trunc = tmp_path / "cut.ter"
    trunc.write_bytes(open(SUNSET, "rb").read()[:500])
    res = runner.invoke(command, [str(trunc), str(tmp_path / "t.obj")])
    assert res.exit_code == 2 and "cut.ter" in res.output and "Traceback" not in res.output
    res = runner.invoke(command, [SUNSET, str(tmp_path / "t.dae")])
    assert res.exit_code == 2 and "unknown mesh format '.dae'" in res.output
    assert not (tmp_path / "t.obj").exists() and not (tmp_path / "t.dae").exists()


def test_farm_terrain_mesh_subprocess(tmp_path):
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": root}
    run = lambda *a: subprocess.run([sys.executable, "-m", "farm.cli", "terrain", "mesh", *a],
                                    capture_output=True, text=True, env=env, cwd=tmp_path)
    res = run(SUNSET, "sun.ply", "-z", "3")
    assert res.returncode == 0, res.stderr
    v, f = read_ply(tmp_path / "sun.ply")
    hf = read_heightfield(SUNSET)
    np.testing.assert_array_equal(v[:, 2], (hf.heights.ravel().astype(np.float64) * 3).astype(np.float32))
    assert len(f) == 131072
    res = run(str(tmp_path / "absent.ter"), "x.stl")
    assert res.returncode == 2 and "absent.ter" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x.stl").exists()


# -- levels of detail that cover the terrain, closed solids (issue 12) -------------------------
def bbox(m: Mesh) -> tuple[float, ...]:
    return tuple(m.vertices[:, :2].min(axis=0).tolist() + m.vertices[:, :2].max(axis=0).tolist())


@pytest.mark.parametrize("split", [2, 4])
def test_every_level_of_a_100_by_70_grid_covers_the_terrain(split):
    from terrain.mesh import lod_meshes

    hf = Heightfield(np.random.default_rng(2).normal(0, 5, (70, 100)).astype(np.float32), spacing=3.0,
                     origin=(500.0, -20.0))
    levels = lod_meshes(hf, split=split)
    assert len(levels) == 8  # 100 → 51 → 26 → 14 → 8 → 5 → 3 → 2 columns
    finer = None
    for k, m in enumerate(levels):
        assert bbox(m) == hf.extent, f"level {k} covers {bbox(m)}, the terrain {hf.extent}"
        a, b, c = (m.vertices[m.faces[:, q], :2] for q in range(3))
        area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        assert area.min() > 0 and area.sum() == pytest.approx(99 * 3.0 * 69 * 3.0)  # tiles the whole plan
        corners = m.vertices[: m.n_vertices - (split == 4) * (m.n_faces // 4)]
        if finer is not None:  # nested: every vertex of a level is a vertex of the finer one, same height
            known = {tuple(p) for p in finer.tolist()}
            assert all(tuple(p) in known for p in corners.tolist())
        else:
            np.testing.assert_array_equal(corners[:, 2], hf.heights.ravel())
        finer = corners
    # level k keeps the columns 0, 2^k, 2·2^k, … and the last one
    xs = np.unique(levels[3].vertices[:, 0]) if split == 2 else None
    if xs is not None:
        np.testing.assert_array_equal(xs, 500.0 + 3.0 * np.r_[0:100:8, 99])


def test_the_old_pyramid_levels_do_shrink():
    hf = Heightfield(np.zeros((70, 100), np.float32), spacing=3.0)
    assert pyramid(hf)[1].extent == (0.0, 0.0, 294.0, 204.0)  # why meshes are built by lod_meshes


def watertight(m: Mesh) -> None:
    edges = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == len(edges), "an edge is used twice in the same direction"
    assert all((b, a) in directed for a, b in directed), "an edge belongs to one face only"
    _, counts = np.unique(np.sort(edges, axis=1), axis=0, return_counts=True)
    assert (counts == 2).all()
    normals = m.face_normals()
    assert (np.linalg.norm(normals, axis=1) > 0.5).all(), "degenerate faces"


def signed_volume(tris: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum() / 6.0)


@pytest.mark.parametrize("split", [2, 4])
def test_closed_solid_of_a_plane_is_watertight_with_the_analytic_volume(split):
    from terrain.mesh import close_mesh

    y, x = np.mgrid[0:21, 0:33].astype(float)
    plane = Heightfield((0.3 * x * 5 - 0.2 * y * 5 + 40).astype(np.float32), spacing=5.0, origin=(100.0, 200.0))
    m = close_mesh(grid_mesh(plane, split), base=10.0)
    watertight(m)
    mean_height = 40 + 0.3 * 80 - 0.2 * 50  # the plane at the centre of the 160 × 100 m plan
    assert m.volume() == pytest.approx(160 * 100 * (mean_height - 10.0), rel=1e-12)
    assert signed_volume(m.vertices[m.faces]) > 0  # normals out
    flat = close_mesh(grid_mesh(Heightfield(np.full((4, 6), 7.0, np.float32), spacing=2.0)))
    watertight(flat)
    assert flat.vertices[:, 2].min() == pytest.approx(7.0 - 0.05 * 6.0)  # flat: a twentieth of the short side
    assert flat.volume() == pytest.approx(10 * 6 * 0.3)
    # a TIN of spot heights closes too (its rim is the convex hull)
    from terrain.points import SpotHeights
    from terrain.tin import triangulate

    rng = np.random.default_rng(5)
    px, py = rng.uniform(0, 100, 300), rng.uniform(0, 100, 300)
    tin = triangulate(SpotHeights.from_arrays(px, py, 2 * px + py)).to_mesh()
    solid = close_mesh(tin, base=-5.0)
    watertight(solid)
    a, b, c = (tin.vertices[tin.faces[:, q]] for q in range(3))
    plan = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    prism = plan * ((a[:, 2] + b[:, 2] + c[:, 2]) / 3 + 5.0)  # exact for a plane over each triangle
    assert solid.volume() == pytest.approx(prism.sum(), rel=1e-12)


def test_closed_stl_read_back_is_watertight(tmp_path):
    hf = read_heightfield(SUNSET)
    small = Heightfield(hf.heights[:40, :57], hf.spacing, hf.origin)
    write_mesh(tmp_path / "s.stl", grid_mesh(small), exaggeration=2.0, closed=True, base=-1000.0)
    normals, tris = read_stl(tmp_path / "s.stl")
    # weld the facets' corners by their exact float32 coordinates, then check the solid
    verts, index = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    m = Mesh(verts, index.reshape(-1, 3))
    watertight(m)
    assert m.n_faces == 2 * 56 * 39 + 2 * 2 * (56 + 39) + (2 * (56 + 39) - 2)
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert (np.einsum("ij,ij->i", cross, normals) > 0).all()  # stored normals agree with the winding
    assert verts[:, 2].min() == -2000.0  # the base, exaggerated with the rest
    h = small.heights.astype(np.float64) * 2
    # volume of the bilinear-free split-2 surface: sum over triangles of plan area × mean height above the base
    expect = sum(0.5 * 30 * 30 * ((h[j, i] + h[j, i + 1] + h[j + 1, i + 1]) + (h[j, i] + h[j + 1, i + 1] + h[j + 1, i])) / 3
                 for j in range(39) for i in range(56)) + 56 * 39 * 900 * 2000
    assert signed_volume(tris.astype(np.float64)) == pytest.approx(expect, rel=1e-6)


def test_closing_refuses_what_it_cannot_close():
    from terrain.mesh import close_mesh

    h = np.zeros((6, 6), np.float32)
    mask = np.zeros(h.shape, bool)
    mask[2:4, 2:4] = True  # a hole inside: two rims
    with pytest.raises(TerrainError, match="more than one rim"):
        close_mesh(grid_mesh(Heightfield(h, 1.0, nodata=mask)))
    with pytest.raises(TerrainError, match="below the surface's lowest point"):
        close_mesh(grid_mesh(Heightfield(h, 1.0)), base=0.0)
    closed = close_mesh(grid_mesh(Heightfield(h, 1.0)), base=-1.0)
    with pytest.raises(TerrainError, match="closed already"):
        close_mesh(closed)


def test_cli_solid_and_lod_on_a_non_power_of_two_grid(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_mesh import command
    from terrain import write_heightfield

    hf = Heightfield(np.random.default_rng(7).uniform(0, 20, (70, 100)).astype(np.float32), spacing=3.0)
    src = tmp_path / "t.exr"
    write_heightfield(src, hf)
    res = CliRunner().invoke(command, [str(src), str(tmp_path / "t.stl"), "--lod", "3", "--solid", "--base", "-5"])
    assert res.exit_code == 0, res.output
    for k in range(3):
        normals, tris = read_stl(tmp_path / f"t_lod{k}.stl")
        verts, index = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
        watertight(Mesh(verts, index.reshape(-1, 3)))
        assert verts[:, :2].min(axis=0).tolist() == [0, 0] and verts[:, :2].max(axis=0).tolist() == [297, 207]
        assert verts[:, 2].min() == -5.0
    res = CliRunner().invoke(command, [str(src), str(tmp_path / "u.stl"), "--base", "-5"])
    assert res.exit_code == 2 and "--base applies to --solid" in res.output


def test_docstring_examples():
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module("terrain.mesh"), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
