"""Cube faces → dome master (angular fisheye) or equirectangular panorama.

Both take a mapping face letter → (N, N, C) array (docs/conventions.md's letters
and orientations; float or integer, any channel count) and return the
assembled image in the same dtype. Float data is never clamped or quantised.
Filtering is bilinear and crosses face edges without seams (the neighbouring
face is sampled, nothing is clamped); ``supersample=s`` averages s×s samples
per output pixel.

Alpha: with ``alpha="auto"`` an input of 2 or 4 channels has its last channel
taken as alpha and sampled like the others. A fisheye always leaves the outside
of its circle black with alpha 0: when the input has no alpha channel one is
appended (the fraction of the pixel inside the circle); ``alpha="add"`` always
appends it (for callers that know the channel names, e.g. RGBZ), ``alpha=None``
never does. Colour is not premultiplied by that coverage beyond what the
samples outside the circle (black) contribute at the rim. An equirect panorama covers every pixel and adds
no channel.

Example
-------
>>> import numpy as np
>>> faces = {f: np.full((8, 8, 3), i, np.float32) for i, f in enumerate("frblt")}
>>> cube_to_fisheye(faces, 16).shape
(16, 16, 4)
>>> cube_to_equirect({**faces, "d": faces["f"]}, 32).shape
(16, 32, 3)
"""
from __future__ import annotations

from typing import Literal, Mapping

import numpy as np

from .errors import ProjectionError
from .remap import equirect_remap, fisheye_remap, remap_for
from .rigs import FACES
from .sample import apply_remap

__all__ = ["cube_to_fisheye", "cube_to_equirect", "cube_to_projection", "has_alpha"]


def has_alpha(channels: int | tuple[str, ...]) -> bool:
    """Whether an image with these channels (a count, or names) carries alpha (names: 'A' present)."""
    if isinstance(channels, int):
        return channels in (2, 4)
    return any(c.upper() in ("A", "ALPHA") or c.upper().endswith(".A") for c in channels)


def _faces(faces: Mapping[str, np.ndarray]) -> tuple[tuple[str, ...], list[np.ndarray], int]:
    unknown = sorted(set(faces) - set(FACES))
    if unknown:
        raise ProjectionError(f"unknown cube face letter(s) {', '.join(map(repr, unknown))}; known: {' '.join(FACES)}")
    letters = tuple(f for f in FACES if f in faces)
    if not letters:
        raise ProjectionError("no cube faces given")
    arrays = []
    shape0 = None
    for f in letters:
        a = np.asarray(faces[f])
        if a.ndim == 2:
            a = a[..., None]
        if a.ndim != 3 or a.shape[0] != a.shape[1]:
            raise ProjectionError(f"face '{f}' must be a square (N, N[, C]) image, got shape {a.shape}")
        if a.dtype.kind not in "fui":
            raise ProjectionError(f"face '{f}' has non-numeric dtype {a.dtype}")
        if shape0 is None:
            shape0, first = a.shape, f
        elif a.shape != shape0:
            raise ProjectionError(f"face '{f}' is {a.shape}, face '{first}' is {shape0}: all faces must match")
        arrays.append(a)
    return letters, arrays, shape0[0]


def cube_to_fisheye(
    faces: Mapping[str, np.ndarray],
    size: int,
    aperture: float = 180.0,
    tilt: float = 0.0,
    supersample: int = 1,
    *,
    alpha: Literal["auto", "add"] | None = "auto",
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Assemble an angular fisheye dome master (docs/conventions.md, "Angular fisheye").

    Parameters
    ----------
    faces : mapping of str to ndarray
        Face letter (f r b l t d) → (N, N[, C]) image; only the faces the dome needs
        must be present (5 for a dome of at most 180°, see :func:`projections.fisheye_faces`).
    size : int
        Side of the square output in pixels.
    aperture : float
        Fisheye field of view in degrees (up to 360).
    tilt : float
        Degrees the view axis leans from the zenith toward the front (90: forward-looking).
    supersample : int
        Samples per output pixel along each axis.
    alpha : "auto", "add" or None
        See the module docstring: "auto" appends a coverage alpha when the input has none.
    out : ndarray, optional
        A C-contiguous buffer of the result's shape and (float) dtype to fill, reused
        across frames to save allocating (and page-faulting) a fresh image each time.

    Returns
    -------
    ndarray
        (size, size, C) or (size, size, C + 1), the input's dtype.

    Raises
    ------
    MissingFaceError
        A face the dome needs is absent.

    Examples
    --------
    >>> import numpy as np
    >>> faces = {f: np.ones((4, 4, 4), np.float32) for f in "frblt"}
    >>> out = cube_to_fisheye(faces, 8)
    >>> float(out[0, 0, 3]), float(out[4, 4, 3])
    (0.0, 1.0)
    """
    letters, arrays, n = _faces(faces)
    remap = fisheye_remap(int(size), n, float(aperture), float(tilt), int(supersample), letters)
    if alpha not in ("auto", "add", None):
        raise ProjectionError(f"alpha must be 'auto', 'add' or None, got {alpha!r}")
    add = alpha == "add" or (alpha == "auto" and not has_alpha(arrays[0].shape[2]))
    return apply_remap(remap, arrays, coverage=add, out=out)


def cube_to_equirect(faces: Mapping[str, np.ndarray], width: int, supersample: int = 1, *,
                     out: np.ndarray | None = None) -> np.ndarray:
    """Assemble an equirectangular panorama, ``width`` × ``width/2`` (docs/conventions.md).

    Parameters
    ----------
    faces : mapping of str to ndarray
        All six faces, letter → (N, N[, C]) image.
    width : int
        Output width in pixels (even); the height is half.
    supersample : int
        Samples per output pixel along each axis.
    out : ndarray, optional
        A buffer to fill, as for :func:`cube_to_fisheye`.

    Returns
    -------
    ndarray
        (width/2, width, C) in the input's dtype.

    Examples
    --------
    >>> import numpy as np
    >>> faces = {f: np.full((4, 4), 7, np.uint8) for f in "frbltd"}
    >>> cube_to_equirect(faces, 16)[0, 0].tolist()
    [7]
    """
    letters, arrays, n = _faces(faces)
    remap = equirect_remap(int(width), n, int(supersample), letters)
    return apply_remap(remap, arrays, out=out)


def cube_to_projection(faces: Mapping[str, np.ndarray], assembly, *, alpha: Literal["auto", "add"] | None = "auto",
                       out: np.ndarray | None = None) -> np.ndarray:
    """Assemble any registered projection (``assembly.kind`` in ``projections.PROJECTIONS``) from cube faces.

    ``alpha`` as for :func:`cube_to_fisheye`, for projections with pixels outside the image
    (``Projection.outside``: dome masters); others add no channel.

    Examples
    --------
    >>> import numpy as np
    >>> from projections import Assembly
    >>> faces = {f: np.ones((4, 4, 3), np.float32) for f in "frbl"}
    >>> cube_to_projection(faces, Assembly.make("cylindrical", width=32, height=8)).shape
    (8, 32, 3)
    """
    from .proj import PROJECTIONS

    letters, arrays, n = _faces(faces)
    remap = remap_for(assembly, n, letters)
    if alpha not in ("auto", "add", None):
        raise ProjectionError(f"alpha must be 'auto', 'add' or None, got {alpha!r}")
    add = PROJECTIONS[assembly.kind].outside and (alpha == "add" or (alpha == "auto" and not has_alpha(arrays[0].shape[2])))
    return apply_remap(remap, arrays, coverage=add, out=out)
