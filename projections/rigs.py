"""Rigs: the views a frame needs and how they are assembled (docs/architecture.md, "Rigs").

A rig is a frozen dataclass whose fields are the ``view:`` section of a job
spec (``view: {fisheye: {size: 2048, aperture: 180}}`` picks
``RIGS["fisheye"]``). ``views(camera)`` turns the frame's camera (position and
angles) into the cameras to render; ``assembly()`` says what joins them.

Example
-------
>>> from projections.camera import Camera
>>> rig = FisheyeRig(size=1024, face_size=512)
>>> [v.name for v in rig.views(Camera(heading=30.0))]
['f', 'r', 'b', 'l', 't']
>>> rig.assembly().kind
'fisheye'
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from .camera import Camera, basis_to_angles
from .camera import _basis as _float_basis
from .errors import ProjectionError, ProjectionParameterError
from .proj import PROJECTIONS
from .registry import Registry
from .stereo import stereo_widen

__all__ = [
    "View", "Assembly", "MonoRig", "StereoRig", "CubeRig", "FisheyeRig", "EquirectRig", "RIGS",
    "FACES", "face_basis", "face_camera", "face_views", "fisheye_faces", "eye_offset",
]

#: Face letters in the order rigs render them (docs/conventions.md's table).
FACES: tuple[str, ...] = ("f", "r", "b", "l", "t", "d")


@dataclass(frozen=True)
class View:
    """One image a frame needs: ``name`` ("main", "L", "R" or a face letter), its camera,
    and for the stereo crop route the columns (left, right) the assembly drops after rendering."""

    name: str
    camera: Camera
    crop: tuple[int, int] | None = None


@dataclass(frozen=True)
class Assembly:
    """How a frame's views become its output: ``kind`` (a projection's name, or "stereo_crop")
    and frozen ``params`` as sorted (key, value) items; read them with ``a["size"]`` or ``a.get``.

    Projection assemblies (fisheye, equirect, ...) take the face images in the order of ``params["faces"]``;
    ``keep_faces`` says whether the faces survive assembly. The stereo crop takes (L, R) wide
    eyes and writes (L, R) with ``params["crop"]`` columns dropped.
    """

    kind: str
    params: tuple[tuple[str, Any], ...] = ()

    #: Kinds besides the projections of ``projections.proj.PROJECTIONS`` (each one an assembly kind).
    OTHER_KINDS: ClassVar[tuple[str, ...]] = ("stereo_crop", "ods_slit")

    def __post_init__(self) -> None:
        if self.kind not in self.OTHER_KINDS and self.kind not in PROJECTIONS:
            known = ", ".join((*PROJECTIONS.names(), *self.OTHER_KINDS))
            raise ProjectionParameterError("kind", f"unknown assembly kind {self.kind!r} (known: {known})")

    @classmethod
    def make(cls, kind: str, **params: Any) -> "Assembly":
        """``Assembly.make("fisheye", size=2048)``: params as keywords (tuples, not lists)."""
        return cls(kind, tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in params.items())))

    def __getitem__(self, key: str) -> Any:
        for k, v in self.params:
            if k == key:
                return v
        raise KeyError(key)

    def get(self, key: str, default: Any = None) -> Any:
        try:
            return self[key]
        except KeyError:
            return default

    def to_dict(self) -> dict:
        """Plain ``{"kind": ..., "params": {...}}`` (JSON-friendly apart from tuples)."""
        return {"kind": self.kind, "params": dict(self.params)}

    @classmethod
    def from_dict(cls, data: dict) -> "Assembly":
        return cls.make(data["kind"], **dict(data.get("params", {})))


# --- cube faces -------------------------------------------------------------------------------

def face_basis(letter: str, right, up, forward) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World (right, up, forward) of cube face ``letter`` for a rig with the given basis.

    From docs/conventions.md's table: face r's pixel (a, b) looks along (1, b, −a) in rig-local
    coordinates, so its image right is −forward, its up is up and its axis is right; etc.
    """
    R, U, F = (np.asarray(v, dtype=float) for v in (right, up, forward))
    table = {
        "f": (R, U, F),
        "r": (-F, U, R),
        "b": (-R, U, -F),
        "l": (F, U, -R),
        "t": (R, -F, U),
        "d": (R, F, -U),
    }
    try:
        return table[letter]
    except KeyError:
        raise ProjectionParameterError("face", f"unknown cube face {letter!r} (known: {', '.join(FACES)})") from None


def _neg(v):
    return (-v[0], -v[1], -v[2])


# face_basis's table on plain float triples: the planner builds one camera per face per frame.
_FACE_TABLE = {
    "f": lambda R, U, F: (R, U, F),
    "r": lambda R, U, F: (_neg(F), U, R),
    "b": lambda R, U, F: (_neg(R), U, _neg(F)),
    "l": lambda R, U, F: (F, U, _neg(R)),
    "t": lambda R, U, F: (R, _neg(F), U),
    "d": lambda R, U, F: (R, F, _neg(U)),
}


def face_camera(camera: Camera, letter: str, face_size: int) -> Camera:
    """The 90° square camera of face ``letter`` of a cube rig whose front is ``camera``."""
    try:
        turn = _FACE_TABLE[letter]
    except (KeyError, TypeError):
        face_basis(letter, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0))  # raises the error naming the faces
        raise
    h, p, b = basis_to_angles(*turn(*_float_basis(camera.heading, camera.pitch, camera.bank)))
    return Camera(position=camera.position, heading=h, pitch=p, bank=b, fov=90.0, width=face_size, height=face_size)


def face_views(camera: Camera, letters: tuple[str, ...], face_size: int) -> tuple[View, ...]:
    """The face views ``letters`` of a cube rig whose front is ``camera``: what every projection rig renders."""
    return tuple(View(f, face_camera(camera, f, face_size)) for f in letters)


def fisheye_faces(aperture: float, tilt: float, faces: int | None = None) -> tuple[str, ...]:
    """Faces a dome of ``aperture`` degrees tilted by ``tilt`` needs (docs/conventions.md's rule).

    Five faces drop ``d`` for |tilt| <= 45 and ``b`` for 45 < tilt <= 135; anything wider
    than 180 degrees, or tilted further, needs all six. ``faces=None`` picks the smallest.
    """
    five = None
    if aperture <= 180.0:
        if -45.0 <= tilt <= 45.0:
            five = tuple(f for f in FACES if f != "d")
        elif 45.0 < tilt <= 135.0:
            five = tuple(f for f in FACES if f != "b")
    if faces is None:
        return five or FACES
    if faces == 6:
        return FACES
    if faces == 5 and five is not None:
        return five
    raise ProjectionParameterError("faces", f"a {aperture:g} degree dome tilted {tilt:g} degrees cannot be covered by "
                                            f"{faces} faces")


def eye_offset(camera: Camera, eye: str, eye_separation: float) -> tuple[float, float, float]:
    """Position of eye ``L`` (−e/2 along the camera's right) or ``R`` (+e/2)."""
    right = camera.basis()[0]
    sign = -0.5 if eye == "L" else 0.5
    return tuple(float(v) for v in np.asarray(camera.position, dtype=float) + sign * eye_separation * right)


def _doc(text: str, **kw: Any) -> dict:
    return {"metadata": {"doc": text}, **kw}


#: Largest image side a rig renders or assembles, in pixels (a 16K dome master is 16384).
MAX_IMAGE_SIDE = 32768
#: Largest cube face side (the remap addresses at most 16384² pixels per face).
MAX_FACE_SIZE = 16384
#: Most samples per output pixel along each axis; the sampled grid (side × supersample) is also at most MAX_IMAGE_SIDE.
MAX_SUPERSAMPLE = 16


def _check_size(problems: list, name: str, value: int, limit: int = MAX_IMAGE_SIDE) -> None:
    # Sizes are bounded before anything is allocated: a remap or image is side² pixels.
    if not isinstance(value, int) or value < 1:
        problems.append((name, f"must be a positive integer, got {value!r}"))
    elif value > limit:
        problems.append((name, f"must be at most {limit}, got {value}"))


def _check_supersample(problems: list, side: int, supersample: int) -> None:
    before = len(problems)
    _check_size(problems, "supersample", supersample, MAX_SUPERSAMPLE)
    if len(problems) == before and isinstance(side, int) and side * supersample > MAX_IMAGE_SIDE:
        problems.append(("supersample", f"{side} pixels × supersample {supersample} = {side * supersample} samples "
                                        f"across, more than the limit of {MAX_IMAGE_SIDE}"))


def _check_fov(problems: list, name: str, value: float | None) -> None:
    if value is not None and not (0.0 < value < 180.0):
        problems.append((name, f"must be in (0, 180) degrees, got {value!r}"))


# --- rigs -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MonoRig:
    """One ordinary camera."""

    width: int = field(default=640, **_doc(f"image width in pixels (1 to {MAX_IMAGE_SIDE})"))
    height: int = field(default=480, **_doc(f"image height in pixels (1 to {MAX_IMAGE_SIDE})"))
    fov: float | None = field(default=None, **_doc("horizontal field of view in degrees; default: the camera path's"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        _check_size(problems, "height", self.height)
        _check_fov(problems, "fov", self.fov)
        return problems

    def views(self, camera: Camera) -> tuple[View, ...]:
        fov = camera.fov if self.fov is None else self.fov
        return (View("main", camera.replace(width=self.width, height=self.height, fov=fov, shift=(0.0, 0.0))),)

    def assembly(self) -> Assembly | None:
        return None


@dataclass(frozen=True)
class StereoRig:
    """A parallel stereo pair converging at the zero-parallax distance (docs/conventions.md, "Stereo pairs")."""

    width: int = field(default=1920, **_doc(f"final width of each eye's image in pixels (1 to {MAX_IMAGE_SIDE})"))
    height: int = field(default=1080, **_doc(f"image height in pixels (1 to {MAX_IMAGE_SIDE})"))
    eye_separation: float = field(default=0.065, **_doc("distance between the eyes in metres"))
    zero_parallax: float = field(default=10.0, **_doc("distance in metres that appears on the screen plane"))
    method: Literal["offaxis", "crop"] = field(
        default="crop",
        **_doc("'crop': render each eye wider with a symmetric frustum and crop (any renderer, Terragen); "
               "'offaxis': render the shifted frustum directly (renderers that support it)"),
    )
    fov: float | None = field(default=None, **_doc("final horizontal field of view in degrees; default: the camera path's"))
    keep_wide: bool = field(default=False, **_doc("crop method: keep the widened eye renders after cropping"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        _check_size(problems, "height", self.height)
        _check_fov(problems, "fov", self.fov)
        if self.eye_separation < 0:
            problems.append(("eye_separation", f"must be >= 0 m, got {self.eye_separation!r}"))
        if not self.zero_parallax > 0:
            problems.append(("zero_parallax", f"must be > 0 m, got {self.zero_parallax!r}"))
        if self.method not in ("offaxis", "crop"):
            problems.append(("method", f"must be 'offaxis' or 'crop', got {self.method!r}"))
        if not problems and self.method == "crop" and self.fov is not None:
            # The widened eye is what gets allocated: bound it too (with the camera path's fov the
            # planner meets the same limit).
            try:
                wide = self.widen(self.fov)
            except ProjectionError as exc:
                problems.append(("eye_separation", str(exc)))
            else:
                if wide.width > MAX_IMAGE_SIDE:
                    problems.append(("eye_separation", f"the widened eye would be {wide.width} pixels wide, more than "
                                                       f"the limit of {MAX_IMAGE_SIDE}; lower eye_separation or raise "
                                                       "zero_parallax"))
        return problems

    def widen(self, fov: float):
        """:func:`stereo_widen` for this rig at final aperture ``fov``."""
        return stereo_widen(self.width, fov, self.eye_separation, self.zero_parallax)

    def views(self, camera: Camera) -> tuple[View, ...]:
        fov = camera.fov if self.fov is None else self.fov
        wide = self.widen(fov)
        out = []
        for eye, sign in (("L", 1.0), ("R", -1.0)):
            pos = eye_offset(camera, eye, self.eye_separation)
            if self.method == "crop":
                cam = camera.replace(position=pos, width=wide.width, height=self.height, fov=wide.aperture, shift=(0.0, 0.0))
                crop = (wide.crop, 0) if eye == "L" else (0, wide.crop)
                out.append(View(eye, cam, crop))
            else:
                # The same window as the crop route: centred at x/z = ±t·D/W (D rounded, so both routes agree).
                shift = (sign * wide.crop / self.width, 0.0)
                out.append(View(eye, camera.replace(position=pos, width=self.width, height=self.height, fov=fov, shift=shift)))
        return tuple(out)

    def assembly(self) -> Assembly | None:
        if self.method != "crop":
            return None
        # The crop D follows from the fov, which may come from the camera path and change per
        # frame, so the assembly carries the final width and takes D = rendered width - width.
        return Assembly.make("stereo_crop", width=self.width, height=self.height, keep_faces=self.keep_wide)


@dataclass(frozen=True)
class CubeRig:
    """The faces of a cube (docs/conventions.md's table), kept as separate images."""

    face_size: int = field(default=1024, **_doc(f"side of each square face in pixels (1 to {MAX_FACE_SIZE})"))
    faces: int = field(default=6, **_doc("6, or 5 to drop the down face (d)"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "face_size", self.face_size, MAX_FACE_SIZE)
        if self.faces not in (5, 6):
            problems.append(("faces", f"must be 5 or 6, got {self.faces!r}"))
        return problems

    def face_letters(self) -> tuple[str, ...]:
        return FACES if self.faces == 6 else FACES[:5]

    def views(self, camera: Camera) -> tuple[View, ...]:
        return tuple(View(f, face_camera(camera, f, self.face_size)) for f in self.face_letters())

    def assembly(self) -> Assembly | None:
        return None


@dataclass(frozen=True)
class FisheyeRig:
    """An angular fisheye dome master assembled from 5 or 6 cube faces."""

    size: int = field(default=2048, **_doc(f"side of the square dome master in pixels (1 to {MAX_IMAGE_SIDE})"))
    aperture: float = field(default=180.0, **_doc("field of view of the fisheye in degrees (up to 360)"))
    tilt: float = field(default=0.0, **_doc("degrees the dome's zenith leans toward the front (90: forward-looking)"))
    face_size: int = field(default=1024, **_doc(f"side of each rendered cube face in pixels (1 to {MAX_FACE_SIZE})"))
    faces: int | None = field(
        default=None,
        **_doc("5 or 6 cube faces; default: 5 when they cover the dome (aperture <= 180; d dropped for "
               "tilt <= 45, b above), else 6"),
    )
    keep_faces: bool = field(default=False, **_doc("keep the cube faces after assembly"))
    supersample: int = field(default=1, **_doc(f"samples per output pixel along each axis (antialiasing; 1 to "
                                               f"{MAX_SUPERSAMPLE}, and side × supersample at most {MAX_IMAGE_SIDE})"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "size", self.size)
        _check_size(problems, "face_size", self.face_size, MAX_FACE_SIZE)
        _check_supersample(problems, self.size, self.supersample)
        if not (0.0 < self.aperture <= 360.0):
            problems.append(("aperture", f"must be in (0, 360] degrees, got {self.aperture!r}"))
        if not (-180.0 <= self.tilt <= 180.0):
            problems.append(("tilt", f"must be in [-180, 180] degrees, got {self.tilt!r}"))
        if self.faces is not None and self.faces not in (5, 6):
            problems.append(("faces", f"must be 5 or 6, got {self.faces!r}"))
        elif self.faces == 5 and not problems:
            try:
                fisheye_faces(self.aperture, self.tilt, 5)
            except ValueError:
                problems.append(("faces", f"5 faces cannot cover a {self.aperture:g} degree dome tilted "
                                          f"{self.tilt:g} degrees (that needs faces: 6)"))
        return problems

    def face_letters(self) -> tuple[str, ...]:
        return fisheye_faces(self.aperture, self.tilt, self.faces)

    def views(self, camera: Camera) -> tuple[View, ...]:
        return tuple(View(f, face_camera(camera, f, self.face_size)) for f in self.face_letters())

    def assembly(self) -> Assembly | None:
        return Assembly.make(
            "fisheye", size=self.size, aperture=float(self.aperture), tilt=float(self.tilt),
            supersample=self.supersample, keep_faces=self.keep_faces, faces=self.face_letters(),
            face_size=self.face_size,
        )


@dataclass(frozen=True)
class EquirectRig:
    """A full equirectangular panorama (width = 2 × height) assembled from 6 cube faces."""

    width: int = field(default=4096, **_doc(f"panorama width in pixels (height is half; 2 to {MAX_IMAGE_SIDE})"))
    face_size: int = field(default=1024, **_doc(f"side of each rendered cube face in pixels (width/4 matches the equator; "
                                                f"1 to {MAX_FACE_SIZE})"))
    keep_faces: bool = field(default=False, **_doc("keep the cube faces after assembly"))
    supersample: int = field(default=1, **_doc(f"samples per output pixel along each axis (antialiasing; 1 to "
                                               f"{MAX_SUPERSAMPLE}, and side × supersample at most {MAX_IMAGE_SIDE})"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        _check_size(problems, "face_size", self.face_size, MAX_FACE_SIZE)
        _check_supersample(problems, self.width, self.supersample)
        if isinstance(self.width, int) and self.width % 2:
            problems.append(("width", f"must be even (height = width / 2), got {self.width}"))
        return problems

    def views(self, camera: Camera) -> tuple[View, ...]:
        return tuple(View(f, face_camera(camera, f, self.face_size)) for f in FACES)

    def assembly(self) -> Assembly | None:
        return Assembly.make(
            "equirect", width=self.width, supersample=self.supersample, keep_faces=self.keep_faces,
            faces=FACES, face_size=self.face_size,
        )


#: The ``view:`` choices: the rigs that render their views as they are, and every projection's rig
#: (looked up lazily through ``PROJECTIONS``, so a new projection is a rig here without a line).
RIGS = Registry("rig", {
    "mono": MonoRig,
    "stereo": StereoRig,
    "cube": CubeRig,
    **{name: f"{PROJECTIONS.target(name)}.rig" for name in PROJECTIONS},
    "ods": "projections.ods:OdsRig",
    "ods_fisheye": "projections.ods:OdsFisheyeRig",
})
