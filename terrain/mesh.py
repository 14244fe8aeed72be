"""Triangle meshes of terrain: regular-grid meshes, levels of detail, OBJ / PLY / STL export.

A regular grid's four-point cells are generally not planar, so each is split
into triangles (Bourke, "Data reduction in terrain modelling"): into 2 along
the south-west → north-east diagonal, or into 4 around a midpoint whose height
is interpolated (the mean of the four corners, which is the bilinear surface's
height at the cell centre). Faces are counter-clockwise seen from above, so
their normals point up.

:func:`lod_meshes` builds levels of detail by halving the resolution; a
level's vertices are vertices of the level below (the nesting that LOD schemes
rely on to avoid cracks) and every level keeps the last row and column, so each
covers the terrain's full extent. :func:`pyramid` gives the regular heightfields
of every 2^k-th point; only grids of 2^k + 1 points a side halve that way
without losing their north and east edges.

:func:`close_mesh` turns an open surface into a closed solid for 3D printing:
walls straight down from its rim and a flat base (``write_mesh(..., closed=True)``).

Writers pick the format by extension (:func:`write_mesh`), apply vertical
exaggeration (z × factor) as they write, and write atomically (a temporary file
beside the target, then ``os.replace``). OBJ is text with 12 significant
digits (10 µm even at 6,000 km survey coordinates); PLY is binary
little-endian with float32 vertices; STL is binary (80-byte header, uint32
count, 50 bytes per facet), float32 as the format requires — recentre far-from-origin coordinates before writing STL or PLY if
you need better than float32's ~7 digits.

Example
-------
>>> from terrain.heightfield import Heightfield
>>> hf = Heightfield(np.zeros((3, 4), np.float32), spacing=10.0)
>>> grid_mesh(hf).n_faces, grid_mesh(hf, split=4).n_faces
(12, 24)
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import TerrainError, TerrainFormatError, TerrainParameterError
from .formats._atomic import atomic_path
from .heightfield import Heightfield

__all__ = ["Mesh", "grid_mesh", "pyramid", "lod_meshes", "close_mesh", "write_mesh", "write_obj", "write_ply",
           "write_stl", "MESH_WRITERS"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """Vertices (n, 3) float64 in metres and triangular faces (m, 3) int64 indexing them."""

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise TerrainError(f"mesh vertices must be (n, 3), got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise TerrainError(f"mesh faces must be (m, 3) triangles, got shape {f.shape}")
        if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
            raise TerrainError(f"mesh faces index vertices outside 0..{v.shape[0] - 1}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def exaggerated(self, factor: float) -> "Mesh":
        """The same mesh with every z multiplied by ``factor`` (vertical exaggeration)."""
        v = self.vertices.copy()
        v[:, 2] *= float(factor)
        return Mesh(v, self.faces)

    def volume(self) -> float:
        """Signed volume enclosed (divergence theorem): positive for a closed mesh whose normals point out."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def face_normals(self) -> np.ndarray:
        """Unit normals (m, 3) by the right-hand rule; zero for degenerate faces."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def grid_mesh(hf: Heightfield, split: int = 2) -> Mesh:
    """The regular-grid mesh of ``hf``: each cell split into 2 or 4 triangles.

    Vertex ``j·nx + i`` is grid point (i, j) at (origin_x + i·spacing,
    origin_y + j·spacing, heights[j, i]); with ``split=4`` the cell midpoints
    follow, one per complete cell. Cells touching no-data are left out and
    vertices no face uses are dropped, so vertex numbers then shift.

    Example
    -------
    >>> hf = Heightfield(np.array([[0, 0], [0, 4]], np.float32), spacing=2.0)
    >>> m = grid_mesh(hf, split=4)
    >>> m.vertices[-1].tolist()   # the interpolated midpoint
    [1.0, 1.0, 1.0]
    """
    xs, ys = hf.coordinates()
    return _rectilinear_mesh(xs, ys, hf.heights, hf.nodata, split)


def _rectilinear_mesh(xs: np.ndarray, ys: np.ndarray, heights: np.ndarray, nodata: np.ndarray | None,
                      split: int) -> Mesh:
    """:func:`grid_mesh` of a grid whose columns sit at ``xs`` and rows at ``ys`` (any increasing spacing)."""
    if split not in (2, 4):
        raise TerrainParameterError("split", f"must be 2 or 4 triangles per cell, got {split}")
    ny, nx = heights.shape
    xx, yy = np.meshgrid(np.asarray(xs, np.float64), np.asarray(ys, np.float64))
    h = heights.astype(np.float64)
    verts = np.column_stack([xx.ravel(), yy.ravel(), h.ravel()])
    idx = np.arange(ny * nx).reshape(ny, nx)
    a, b = idx[:-1, :-1], idx[:-1, 1:]  # south-west, south-east corners of each cell
    c, d = idx[1:, 1:], idx[1:, :-1]  # north-east, north-west
    full = np.ones((ny - 1, nx - 1), bool)
    if nodata is not None:
        m = nodata
        full = ~(m[:-1, :-1] | m[:-1, 1:] | m[1:, 1:] | m[1:, :-1])
    a, b, c, d = a[full], b[full], c[full], d[full]
    if split == 2:
        faces = np.stack([np.column_stack([a, b, c]), np.column_stack([a, c, d])], axis=1).reshape(-1, 3)
    else:
        mid = ny * nx + np.arange(a.size)
        centre = 0.25 * (verts[a] + verts[b] + verts[c] + verts[d])
        verts = np.vstack([verts, centre])
        faces = np.stack([np.column_stack([a, b, mid]), np.column_stack([b, c, mid]),
                          np.column_stack([c, d, mid]), np.column_stack([d, a, mid])], axis=1).reshape(-1, 3)
    if nodata is not None:  # drop the vertices no face uses (no-data heights among them)
        used = np.zeros(verts.shape[0], bool)
        used[faces.ravel()] = True
        renumber = np.cumsum(used) - 1
        verts, faces = verts[used], renumber[faces]
    return Mesh(verts, faces)


def _binomial_halve(h: np.ndarray, valid: np.ndarray) -> np.ndarray:
    # [1 2 1]/4 low-pass in each direction, normalised over valid samples, before decimation.
    from scipy.ndimage import convolve1d

    w = np.array([0.25, 0.5, 0.25])
    num = np.where(valid, h, 0.0)
    den = valid.astype(np.float64)
    for axis in (0, 1):
        num = convolve1d(num, w, axis=axis, mode="nearest")
        den = convolve1d(den, w, axis=axis, mode="nearest")
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def pyramid(hf: Heightfield, levels: int | None = None, *, smooth: bool = False) -> tuple[Heightfield, ...]:
    """Levels of detail: ``hf`` and successive halvings of its resolution.

    Level k keeps every 2^k-th grid point of ``hf`` (spacing × 2^k, same origin),
    so each level's points are points of every finer level. ``smooth=True``
    low-passes with a [1 2 1]/4 binomial filter before each halving (less
    aliasing, but the coarse heights are then averages, not samples).
    ``levels`` counts all levels including ``hf`` itself; by default halving
    goes on while both sides keep at least 2 points. Unless a side has 2^k + 1
    points, level k stops short of the north or east edge (by less than one
    of its cells): :func:`lod_meshes` gives meshes that cover the full extent.

    Example
    -------
    >>> hf = Heightfield(np.zeros((257, 257), np.float32), spacing=30.0)
    >>> [(p.shape[0], p.spacing) for p in pyramid(hf, 3)]
    [(257, 30.0), (129, 60.0), (65, 120.0)]
    """
    out = [hf]
    while levels is None or len(out) < levels:
        cur = out[-1]
        ny, nx = cur.shape
        if ny < 3 or nx < 3:
            if levels is not None:
                raise TerrainParameterError("levels", f"{levels} asked for, but a {hf.shape[0]}×{hf.shape[1]} grid "
                                   f"halves only {len(out) - 1} times")
            break
        h = cur.heights.astype(np.float64)
        valid = np.ones(cur.shape, bool) if cur.nodata is None else ~cur.nodata
        if smooth:
            h = _binomial_halve(h, valid)
        mask = None if cur.nodata is None else cur.nodata[::2, ::2]
        out.append(Heightfield(h[::2, ::2].astype(np.float32), cur.spacing * 2, cur.origin, mask,
                               {**cur.metadata, "lod": len(out)}))
    return tuple(out)


def _kept(n: int, step: int) -> np.ndarray:
    """Indices 0, step, 2·step, … and always the last: a level's rows or columns."""
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def lod_meshes(hf: Heightfield, levels: int | None = None, split: int = 2, *, smooth: bool = False) -> tuple[Mesh, ...]:
    """Meshes of ``hf`` at successively halved resolution, each covering the terrain's full extent.

    Level k keeps the rows and columns 0, 2^k, 2·2^k, … of ``hf`` and always its
    last row and column, so every level's vertices are vertices of every finer
    level (no cracks between levels) and every level's bounding box is the
    terrain's. On a grid of 2^k + 1 points these are :func:`pyramid`'s levels;
    on any other the last row and column of cells are narrower. ``smooth=True``
    low-passes with a [1 2 1]/4 binomial filter before each halving (by index:
    the narrower edge cells weigh as full ones). ``levels``
    counts all levels including the full one; by default halving goes on while
    both sides keep at least 2 points.

    Example
    -------
    >>> hf = Heightfield(np.zeros((70, 100), np.float32), spacing=10.0)
    >>> [m.vertices[:, :2].max(axis=0).tolist() for m in lod_meshes(hf, 3)]
    [[990.0, 690.0], [990.0, 690.0], [990.0, 690.0]]
    """
    xs, ys = hf.coordinates()
    cols, rows = np.arange(hf.shape[1]), np.arange(hf.shape[0])
    h = hf.heights.astype(np.float64)
    mask = hf.nodata
    out = [_rectilinear_mesh(xs, ys, hf.heights, mask, split)]
    while levels is None or len(out) < levels:
        if rows.size < 3 or cols.size < 3:
            if levels is not None:
                raise TerrainParameterError("levels", f"{levels} asked for, but a {hf.shape[0]}×{hf.shape[1]} grid "
                                                      f"halves only {len(out) - 1} times")
            break
        if smooth:
            h = _binomial_halve(h, np.ones(h.shape, bool) if mask is None else ~mask)
        keep_r, keep_c = _kept(rows.size, 2), _kept(cols.size, 2)
        rows, cols = rows[keep_r], cols[keep_c]
        h = h[np.ix_(keep_r, keep_c)]
        mask = None if mask is None else mask[np.ix_(keep_r, keep_c)]
        out.append(_rectilinear_mesh(xs[cols], ys[rows], h.astype(np.float32), mask, split))
    return tuple(out)


# -- closed solids ---------------------------------------------------------------------------
def _rim(mesh: Mesh) -> np.ndarray:
    """The surface's one boundary loop as vertex indices, in the faces' direction (counter-clockwise)."""
    f = mesh.faces
    n = mesh.n_vertices
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = edges[:, 0] * n + edges[:, 1]
    order = np.sort(key)
    if order.size > 1 and (order[1:] == order[:-1]).any():
        raise TerrainError("mesh has an edge used twice in the same direction (inconsistent or overlapping faces); "
                           "cannot close it")
    reverse = edges[:, 1] * n + edges[:, 0]
    at = np.minimum(np.searchsorted(order, reverse), order.size - 1)
    rim = edges[order[at] != reverse]  # directed edges whose reverse no face has
    if rim.size == 0:
        raise TerrainError("mesh has no open edges: it is closed already")
    nxt = np.full(n, -1, np.int64)
    if np.unique(rim[:, 0]).size != rim.shape[0]:
        raise TerrainError("the surface's rim touches itself at a vertex (no-data cells meeting at a corner?); "
                           "fill the no-data first to close it")
    nxt[rim[:, 0]] = rim[:, 1]
    loop = [int(rim[0, 0])]
    while True:
        step = int(nxt[loop[-1]])
        if step == loop[0]:
            break
        if step < 0 or len(loop) > rim.shape[0]:
            raise TerrainError("the surface's rim is not a closed loop; cannot close it")
        loop.append(step)
    if len(loop) != rim.shape[0]:
        raise TerrainError(f"the surface has more than one rim ({rim.shape[0] - len(loop)} of its {rim.shape[0]} open "
                           "edges are not on the outer one: no-data holes or separate pieces); fill the no-data "
                           "first to close it")
    return np.array(loop, np.int64)


def close_mesh(mesh: Mesh, base: float | None = None) -> Mesh:
    """A closed solid for 3D printing: the surface ``mesh``, walls straight down from its rim, a flat base.

    ``mesh`` is an open surface with its faces counter-clockwise seen from above
    and one rim (a grid mesh without no-data holes, a TIN). Walls run from each
    rim edge down to z = ``base`` and the base is the rim's outline triangulated
    (Shewchuk's Triangle, constrained to the rim, no new vertices), facing down.
    Every edge of the result is shared by exactly two faces, in opposite
    directions, the normals point outwards, and the enclosed volume is that
    under the surface down to ``base``. ``base`` defaults to the lowest vertex
    less a tenth of the height range (a twentieth of the plan's shorter side if
    the surface is flat). Writers apply exaggeration after closing, so it scales
    the base's z too.

    Example
    -------
    >>> solid = close_mesh(grid_mesh(Heightfield(np.full((3, 4), 2.0, np.float32), spacing=1.0)), base=0.0)
    >>> round(solid.volume(), 9)   # 3 × 2 m of plan, 2 m high
    12.0
    """
    import triangle

    loop = _rim(mesh)
    v = mesh.vertices
    xy = v[loop, :2]
    area = 0.5 * float(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1]))
    if not area > 0:
        raise TerrainError("the surface's rim runs clockwise seen from above: its faces must face up to close it")
    lowest = float(v[:, 2].min())
    if base is None:
        relief = float(v[:, 2].max()) - lowest
        span = xy.max(axis=0) - xy.min(axis=0)
        base = lowest - (0.1 * relief if relief > 0 else 0.05 * float(span.min()))
    base = float(base)
    if not (np.isfinite(base) and base < lowest):
        raise TerrainParameterError("base", f"must be below the surface's lowest point {lowest:g}, got {base:g}")
    n, k = mesh.n_vertices, loop.size
    bottom = np.column_stack([xy, np.full(k, base)])
    top_a, top_b = loop, np.roll(loop, -1)
    low_a = n + np.arange(k)
    low_b = np.roll(low_a, -1)
    walls = np.concatenate([np.column_stack([top_b, top_a, low_a]), np.column_stack([top_b, low_a, low_b])])
    seg = np.column_stack([np.arange(k), np.roll(np.arange(k), -1)])
    tri = triangle.triangulate({"vertices": xy, "segments": seg}, "pQ")
    if tri["vertices"].shape[0] != k:
        raise TerrainError("the surface's rim crosses itself in plan; cannot close it")
    t = tri["triangles"].astype(np.int64)
    p0, p1, p2 = xy[t[:, 0]], xy[t[:, 1]], xy[t[:, 2]]
    up = (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p1[:, 1] - p0[:, 1]) * (p2[:, 0] - p0[:, 0]) > 0
    t[up] = t[up][:, ::-1]  # the base faces down
    return Mesh(np.vstack([v, bottom]), np.concatenate([mesh.faces, walls, n + t]))


# -- writers ---------------------------------------------------------------------------------
def _prepare(mesh: Mesh, exaggeration: float, path, closed: bool = False, base: float | None = None) -> Mesh:
    if not np.isfinite(exaggeration):
        raise TerrainParameterError("exaggeration", f"must be a finite number, got {exaggeration}")
    if not np.isfinite(mesh.vertices).all():
        raise TerrainFormatError(path, "mesh has non-finite vertices (no-data heights?); nothing written")
    if closed:
        mesh = close_mesh(mesh, base)
    return mesh if exaggeration == 1.0 else mesh.exaggerated(exaggeration)


def write_obj(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0, *, closed: bool = False,
              base: float | None = None) -> None:
    """Wavefront OBJ: ``v x y z`` lines (metres, z × exaggeration) then 1-based ``f a b c``.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.obj")
    >>> write_obj(p, grid_mesh(Heightfield(np.ones((2, 2), np.float32), 5.0)), exaggeration=3.0)
    >>> open(p).read().splitlines()[1:3]
    ['v 0 0 3', 'v 5 0 3']
    """
    m = _prepare(mesh, exaggeration, path, closed, base)
    head = (f"# tgs-farm terrain mesh: {m.n_vertices} vertices, {m.n_faces} triangles, "
            f"z exaggeration {exaggeration:g}\n")
    with atomic_path(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as fh:
        fh.write(head)
        _write_rows(fh, "v %.12g %.12g %.12g\n", m.vertices)
        _write_rows(fh, "f %d %d %d\n", m.faces + 1)


def _write_rows(fh, fmt: str, rows: np.ndarray, chunk: int = 65536) -> None:
    # One %-format over a repeated pattern per chunk: several times faster than np.savetxt.
    for k in range(0, rows.shape[0], chunk):
        block = rows[k:k + chunk]
        fh.write((fmt * block.shape[0]) % tuple(block.ravel().tolist()))


def write_ply(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0, *, closed: bool = False,
              base: float | None = None) -> None:
    """Binary little-endian PLY: float32 x y z per vertex, uint8 count + int32 indices per face.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.ply")
    >>> write_ply(p, grid_mesh(Heightfield(np.ones((2, 2), np.float32), 5.0)))
    >>> open(p, "rb").read().split(b"end_header")[0].count(b"element")
    2
    """
    m = _prepare(mesh, exaggeration, path, closed, base)
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"comment tgs-farm terrain mesh, z exaggeration {exaggeration:g}\n"
              f"element vertex {m.n_vertices}\nproperty float x\nproperty float y\nproperty float z\n"
              f"element face {m.n_faces}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.zeros(m.n_faces, dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"] = 3
    faces["v"] = m.faces
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(m.vertices.astype("<f4").tobytes())
        fh.write(faces.tobytes())


_STL_FACET = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def write_stl(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0, *, closed: bool = False,
              base: float | None = None) -> None:
    """Binary STL: 80-byte header, uint32 facet count, then per facet normal, 3 vertices, uint16 0.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.stl")
    >>> write_stl(p, grid_mesh(Heightfield(np.ones((3, 3), np.float32), 5.0)))
    >>> int(np.frombuffer(open(p, "rb").read()[80:84], "<u4")[0])
    8
    """
    m = _prepare(mesh, exaggeration, path, closed, base)
    if m.n_faces >= 2**32:
        raise TerrainError(f"{m.n_faces} triangles exceed binary STL's uint32 count")
    # The header must not start with "solid", or readers take the file for ASCII STL.
    header = f"tgs-farm terrain mesh, z exaggeration {exaggeration:g}".encode("ascii")[:80].ljust(80, b" ")
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(header)
        fh.write(np.uint32(m.n_faces).tobytes())
        for k in range(0, m.n_faces, 1 << 20):  # in blocks: a 2048² grid has 8 M facets
            part = Mesh(m.vertices, m.faces[k:k + (1 << 20)])
            facets = np.zeros(part.n_faces, _STL_FACET)
            facets["normal"] = part.face_normals()
            facets["v"] = part.vertices[part.faces]
            fh.write(facets.tobytes())


MESH_WRITERS: dict[str, Callable[..., None]] = {".obj": write_obj, ".ply": write_ply, ".stl": write_stl}


def write_mesh(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0, *, closed: bool = False,
               base: float | None = None) -> None:
    """Write ``mesh`` as OBJ, PLY or binary STL, chosen by the extension of ``path``.

    ``closed=True`` writes the closed solid of :func:`close_mesh` (walls and a
    base at z = ``base``), watertight for 3D printing.

    Example
    -------
    >>> import tempfile
    >>> hf = Heightfield(np.ones((2, 2), np.float32), spacing=1.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "t.stl")
    >>> write_mesh(p, grid_mesh(hf), exaggeration=2.0)
    >>> os.path.getsize(p) == 84 + 50 * 2
    True
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    try:
        writer = MESH_WRITERS[ext]
    except KeyError:
        raise TerrainFormatError(path, f"unknown mesh format {ext or '(no extension)'!r}; "
                                        f"known: {', '.join(sorted(MESH_WRITERS))}") from None
    writer(path, mesh, exaggeration, closed=closed, base=base)
