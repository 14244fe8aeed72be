"""Triangle meshes of terrain: regular-grid meshes, levels of detail, OBJ / PLY / STL export.

A regular grid's four-point cells are generally not planar, so each is split
into triangles (Bourke, "Data reduction in terrain modelling"): into 2 along
the south-west → north-east diagonal, or into 4 around a midpoint whose height
is interpolated (the mean of the four corners, which is the bilinear surface's
height at the cell centre). Faces are counter-clockwise seen from above, so
their normals point up.

:func:`pyramid` builds levels of detail by halving the resolution; a level's
grid points are grid points of the level below (the nesting that LOD schemes
rely on to avoid cracks). Grids of 2^k + 1 points a side halve without losing
their far edges.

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

__all__ = ["Mesh", "grid_mesh", "pyramid", "write_mesh", "write_obj", "write_ply", "write_stl",
           "MESH_WRITERS"]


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
    if split not in (2, 4):
        raise TerrainParameterError("split", f"must be 2 or 4 triangles per cell, got {split}")
    ny, nx = hf.shape
    s = hf.spacing
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
    h = hf.heights.astype(np.float64)
    verts = np.column_stack([(hf.origin[0] + ii * s).ravel(), (hf.origin[1] + jj * s).ravel(), h.ravel()])
    idx = np.arange(ny * nx).reshape(ny, nx)
    a, b = idx[:-1, :-1], idx[:-1, 1:]  # south-west, south-east corners of each cell
    c, d = idx[1:, 1:], idx[1:, :-1]  # north-east, north-west
    full = np.ones((ny - 1, nx - 1), bool)
    if hf.nodata is not None:
        m = hf.nodata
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
    if hf.nodata is not None:  # drop the vertices no face uses (no-data heights among them)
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
    goes on while both sides keep at least 2 points.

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


# -- writers ---------------------------------------------------------------------------------
def _prepare(mesh: Mesh, exaggeration: float, path) -> Mesh:
    if not np.isfinite(exaggeration):
        raise TerrainParameterError("exaggeration", f"must be a finite number, got {exaggeration}")
    if not np.isfinite(mesh.vertices).all():
        raise TerrainFormatError(path, "mesh has non-finite vertices (no-data heights?); nothing written")
    return mesh if exaggeration == 1.0 else mesh.exaggerated(exaggeration)


def write_obj(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0) -> None:
    """Wavefront OBJ: ``v x y z`` lines (metres, z × exaggeration) then 1-based ``f a b c``.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.obj")
    >>> write_obj(p, grid_mesh(Heightfield(np.ones((2, 2), np.float32), 5.0)), exaggeration=3.0)
    >>> open(p).read().splitlines()[1:3]
    ['v 0 0 3', 'v 5 0 3']
    """
    m = _prepare(mesh, exaggeration, path)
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


def write_ply(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0) -> None:
    """Binary little-endian PLY: float32 x y z per vertex, uint8 count + int32 indices per face.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.ply")
    >>> write_ply(p, grid_mesh(Heightfield(np.ones((2, 2), np.float32), 5.0)))
    >>> open(p, "rb").read().split(b"end_header")[0].count(b"element")
    2
    """
    m = _prepare(mesh, exaggeration, path)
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


def write_stl(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0) -> None:
    """Binary STL: 80-byte header, uint32 facet count, then per facet normal, 3 vertices, uint16 0.

    Example
    -------
    >>> import tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "t.stl")
    >>> write_stl(p, grid_mesh(Heightfield(np.ones((3, 3), np.float32), 5.0)))
    >>> int(np.frombuffer(open(p, "rb").read()[80:84], "<u4")[0])
    8
    """
    m = _prepare(mesh, exaggeration, path)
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


def write_mesh(path: str | os.PathLike, mesh: Mesh, exaggeration: float = 1.0) -> None:
    """Write ``mesh`` as OBJ, PLY or binary STL, chosen by the extension of ``path``.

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
    writer(path, mesh, exaggeration)
