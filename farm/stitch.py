"""Stitching frames rendered elsewhere (Terragen, say): plan assemble tasks and run them on dask.

Everything is checked before a task runs: every input exists, the faces of a
frame share one size, the eyes of a pair match, the geometry asks only for
faces that were rendered, sizes and frame counts are within the limits below,
a sidecar is well formed field by field (:func:`read_views_sidecar`), and no
output is one of the inputs. A bad input is a :class:`~farm.errors.TaskInputError`
naming the file (and the field), and then nothing is written.

Each frame is assembled under a staging name (``<root>/.staged/<output>``) and
verified there by the farm's output checks; only a verified image is linked
into place under its own name. A frame that fails its check never displaces
the earlier good file: the bad image is kept as ``<output>.bad`` beside it and
the run reports why. The staged name stays (a hard link, no extra space), so a
second run of the same command does only what is missing.

Example
-------
>>> p = plan_faces("renders/x.%04d.{face}.exr", (0, 1), "fisheye", 2048, "dome.%04d.exr")  # doctest: +SKIP
>>> run_stitch(p).ok                                                                      # doctest: +SKIP
True
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

from jobs.frames import MAX_FRAMES
from jobs.graph import Task, TaskGraph
from projections import FACES, Assembly, image_spec
from projections.errors import ProjectionError
from projections.files import atomic_path, overlapping_paths, same_file
from projections.remap import MissingFaceError, remap_for

from .errors import TaskInputError

__all__ = ["StitchPlan", "expand_pattern", "plan_faces", "plan_stereo", "plan_stereo_sidecar", "run_stitch",
           "read_views_sidecar", "ViewsSidecar", "SidecarImage", "STAGING", "MAX_PIXELS", "MAX_SAMPLES",
           "MAX_SUPERSAMPLE"]

_FRAME = re.compile(r"%(0?\d*)d|(#+)")
_IMAGE_EXTS = (".exr", ".tif", ".tiff", ".png", ".bmp", ".jpg", ".tga")

# Limits, checked before anything is allocated (the frame count is jobs.frames.MAX_FRAMES).
MAX_FRAME_NUMBER = 10**9
#: Output pixels: a 16384² dome master, a 23170-wide panorama.
MAX_PIXELS = 16384 * 16384
#: Output samples (pixels × supersample²): the remap keeps 8 bytes per sample, 2 GiB at this limit.
MAX_SAMPLES = 16384 * 16384
MAX_SUPERSAMPLE = 8
#: Widths and crops a sidecar may name, in pixels.
MAX_SIDECAR_PIXELS = 65536
MAX_SIDECAR_BYTES = 64 << 20
#: Where outputs are written and verified before they are linked into place (relative to the plan's root).
STAGING = ".staged"


@dataclass(frozen=True)
class StitchPlan:
    """The assemble tasks of a stitch, the directory their outputs are relative to, and each task's
    final output files (absolute; ``graph``'s task outputs are their staging names)."""

    graph: TaskGraph
    root: str
    finals: dict[str, tuple[str, ...]] = field(default_factory=dict)


def expand_pattern(pattern: str, frame: int | None = None, **fields: str) -> str:
    """Fill a file pattern: ``%04d``/``%d``/``####`` with the frame, ``{face}``/``{eye}`` with fields.

    Examples
    --------
    >>> expand_pattern("renders/x.%04d.{face}.exr", 7, face="f")
    'renders/x.0007.f.exr'
    >>> expand_pattern("a.####.{eye}.png", 12, eye="L")
    'a.0012.L.png'
    """
    def frame_text(m: re.Match) -> str:
        if frame is None:
            raise TaskInputError(pattern, "names a frame number but no frame was given")
        if m.group(2):
            return f"{frame:0{len(m.group(2))}d}"
        return f"%{m.group(1)}d" % frame

    text = _FRAME.sub(frame_text, pattern)
    for key, value in fields.items():
        text = text.replace("{" + key + "}", value)
    left = re.findall(r"\{(\w+)\}", text)
    if left:
        raise TaskInputError(pattern, f"unknown field {{{left[0]}}} (known here: {', '.join(sorted(fields)) or 'none'})")
    return text


# --- the tgs_interp views sidecar -----------------------------------------------------------------

@dataclass(frozen=True)
class SidecarImage:
    """One image of a ``*.views.json`` sidecar: what stitching needs of it, checked.

    ``crop`` is (left, right) columns to drop after rendering; ``final_width``
    and ``render_width`` are pixels, or None when the sidecar gives none.
    """

    index: int
    image: str
    frame: int
    view: str | None
    crop: tuple[int, int] | None = None
    final_width: int | None = None
    render_width: int | None = None

    @property
    def where(self) -> str:
        return f"images[{self.index}]"


@dataclass(frozen=True)
class ViewsSidecar:
    """A tgs_interp views sidecar, read and checked by :func:`read_views_sidecar`."""

    path: str
    images: tuple[SidecarImage, ...]

    def stereo_pairs(self) -> dict[int, dict[str, SidecarImage]]:
        """Frame → {"L": image, "R": image} (a frame may lack an eye; callers check)."""
        pairs: dict[int, dict[str, SidecarImage]] = {}
        for im in self.images:
            if im.view in ("L", "R"):
                pairs.setdefault(im.frame, {})[im.view] = im
        return pairs


class _DuplicateKey(ValueError):
    pass


_MISSING = object()


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    seen: dict[str, Any] = {}
    for key, value in pairs:
        if key in seen:
            raise _DuplicateKey(f"the key {key!r} appears twice in one object")
        seen[key] = value
    return seen


def _shown(value: Any) -> str:
    try:
        text = json.dumps(value)
    except (RecursionError, ValueError):  # nested almost as deep as the reader allows
        text = type(value).__name__
    return text if len(text) <= 40 else text[:37] + "..."


def read_views_sidecar(path: str | os.PathLike) -> ViewsSidecar:
    """Read a tgs_interp ``*.views.json`` sidecar, checking every field stitching uses.

    Every problem is reported at once, each with its JSON path and what was
    expected (``images[3].crop: expected [left, right] whole numbers of pixels,
    got 8``), as one :class:`TaskInputError` naming the file.

    Examples
    --------
    >>> read_views_sidecar("scripts/flight.views.json").stereo_pairs()[1]["L"].crop   # doctest: +SKIP
    (2, 0)
    """
    path = os.fspath(path)
    try:
        size = os.path.getsize(path)
        if size > MAX_SIDECAR_BYTES:
            raise TaskInputError(path, f"is {size:,} bytes, more than a views sidecar may be ({MAX_SIDECAR_BYTES:,})")
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise TaskInputError(path, "no such file") from None
    except IsADirectoryError:
        raise TaskInputError(path, "is a directory, not a views sidecar") from None
    except OSError as exc:
        raise TaskInputError(path, f"cannot be read ({exc.strerror or exc})") from None
    try:
        data = json.loads(raw.decode("utf-8"), object_pairs_hook=_unique_keys)
    except UnicodeDecodeError as exc:
        raise TaskInputError(path, f"is not UTF-8 text (byte {exc.start}): not a tgs_interp views sidecar") from None
    except json.JSONDecodeError as exc:
        raise TaskInputError(path, f"is not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except RecursionError:
        raise TaskInputError(path, "is nested too deeply to be a views sidecar") from None
    except ValueError as exc:  # a duplicate key, or an integer with more digits than Python converts
        raise TaskInputError(path, f"is not a views sidecar: {exc}") from None
    problems: list[str] = []
    images = _sidecar_images(data, problems)
    if problems:
        head = "" if len(problems) == 1 else f"{len(problems)} problems: "
        more = f"; … and {len(problems) - 10} more" if len(problems) > 10 else ""
        raise TaskInputError(path, head + "; ".join(problems[:10]) + more)
    return ViewsSidecar(path, tuple(images))


def _sidecar_images(data: Any, problems: list[str]) -> list[SidecarImage]:
    if not isinstance(data, dict):
        problems.append(f"expected a JSON object (a tgs_interp views sidecar), got {type(data).__name__} "
                        f"{_shown(data)}")
        return []
    entries = data.get("images", _MISSING)
    if entries is _MISSING:
        problems.append("images: missing (expected the list of rendered images)")
        return []
    if not isinstance(entries, list):
        problems.append(f"images: expected a list of images, got {_shown(entries)}")
        return []
    out, seen = [], {}
    for i, entry in enumerate(entries):
        im = _sidecar_image(i, entry, problems)
        if im is None:
            continue
        key = (im.frame, im.view)
        if im.view is not None and key in seen:
            problems.append(f"images[{i}]: frame {im.frame} view {im.view} again (first at images[{seen[key]}])")
            continue
        seen[key] = i
        out.append(im)
    return out


def _is_whole(value: Any, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def _whole(where: str, value: Any, low: int, high: int, what: str, problems: list[str]) -> int | None:
    if not _is_whole(value, low, high):
        problems.append(f"{where}: expected {what} ({low:,} to {high:,}), got {_shown(value)}")
        return None
    return value


def _sidecar_image(i: int, entry: Any, problems: list[str]) -> SidecarImage | None:
    where = f"images[{i}]"
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected an object with image, frame and view, got {_shown(entry)}")
        return None
    before = len(problems)
    missing = [k for k in ("image", "frame", "view") if k not in entry]
    if missing:
        problems.append(f"{where}: missing {', '.join(missing)}")
        return None
    image = entry["image"]
    if not isinstance(image, str) or not image.strip() or "\0" in image or len(image) > 4096:
        problems.append(f"{where}.image: expected the image's file name without extension, got {_shown(image)}")
    frame = _whole(f"{where}.frame", entry["frame"], -MAX_FRAME_NUMBER, MAX_FRAME_NUMBER, "a whole frame number",
                   problems)
    view = entry["view"]
    if view is not None and (not isinstance(view, str) or not view or len(view) > 16):
        problems.append(f"{where}.view: expected a view name (L, R, a face letter) or null, got {_shown(view)}")
    crop = entry.get("crop")
    if crop is not None:
        if not (isinstance(crop, list) and len(crop) == 2 and all(_is_whole(c, 0, MAX_SIDECAR_PIXELS) for c in crop)):
            problems.append(f"{where}.crop: expected [left, right] whole numbers of pixels (0 to "
                            f"{MAX_SIDECAR_PIXELS:,}) or null, got {_shown(crop)}")
        else:
            crop = (crop[0], crop[1])
    widths = {}
    for key in ("final_width", "render_width"):
        value = entry.get(key)
        widths[key] = None if value is None else _whole(f"{where}.{key}", value, 1, MAX_SIDECAR_PIXELS,
                                                        "a whole number of pixels or null", problems)
    if len(problems) > before:
        return None
    final, render = widths["final_width"], widths["render_width"]
    if final is not None and render is not None and final + sum(crop or (0, 0)) != render:
        problems.append(f"{where}: render_width {render} is not final_width {final} + crop {list(crop or (0, 0))}")
        return None
    return SidecarImage(i, image, frame, view, crop, final, render)


# --- planning -------------------------------------------------------------------------------------

def _check_pattern(pattern: str, what: str, frames: Sequence[int], field: str | None) -> None:
    if len(frames) > 1 and not _FRAME.search(pattern):
        raise TaskInputError(pattern, f"{what} pattern needs a frame number (%04d or ####) for {len(frames)} frames")
    if field and "{" + field + "}" not in pattern:
        raise TaskInputError(pattern, f"{what} pattern needs {{{field}}}")


def _check_frames(frames: tuple[int, ...], what: str) -> None:
    if len(frames) > MAX_FRAMES:
        raise TaskInputError(what, f"{len(frames):,} frames, more than the limit of {MAX_FRAMES:,}")


def _spec(path: str) -> tuple[int, int, tuple[str, ...]]:
    if not os.path.exists(path):
        raise TaskInputError(path, "no such file")
    try:
        return image_spec(path)
    except ProjectionError as exc:
        raise TaskInputError(path, getattr(exc, "message", str(exc))) from None


def _root(outputs: Sequence[str]) -> str:
    dirs = [os.path.dirname(os.path.abspath(o)) for o in outputs]
    return os.path.commonpath(dirs) if dirs else os.getcwd()


def _graph(entries, name: str, extra_inputs: Sequence[str] = ()) -> StitchPlan:
    """entries: (frame, assembly, views, inputs, outputs (absolute), expect, keep)."""
    entries = list(entries)
    outs = [o for e in entries for o in e[4]]
    if len(set(outs)) != len(outs):
        raise TaskInputError(outs[0], "output pattern gives the same file for several frames")
    root = _root(outs)
    staged = {o: os.path.join(root, STAGING, os.path.relpath(o, root)) for o in outs}
    inputs = [i for e in entries for i in e[3]] + list(extra_inputs)
    # No tool harms its input: a final, staged or .bad output that is an input stops the stitch here.
    written = outs + list(staged.values()) + [o + ".bad" for o in outs]
    clash = _overlapping(written, inputs)
    if clash:
        out, inp = clash[0]
        raise TaskInputError(out, f"the output would overwrite the input {inp}; choose another --out")
    tasks, finals = [], {}
    for frame, assembly, views, task_inputs, outputs, expect, keep in entries:
        tid = f"assemble.{frame:04d}"
        tasks.append(Task(
            id=tid, kind="assemble", frame=frame,
            params={"assembly": assembly, "views": tuple(views), "keep_inputs": bool(keep)},
            inputs=tuple(task_inputs), outputs=tuple(os.path.relpath(staged[o], root) for o in outputs), expect=expect,
        ))
        finals[tid] = tuple(outputs)
    return StitchPlan(TaskGraph(tuple(tasks), name=name), root, finals)


def _overlapping(outputs: Sequence[str], inputs: Sequence[str]) -> list[tuple[str, str]]:
    """``overlapping_paths``, asked only of the pairs that can clash: it compares every pair, and a
    hundred frames of six faces make 180,000 pairs (30 s)."""
    def keys(path: str) -> set:
        found = {os.path.realpath(path)}
        try:
            st = os.stat(path)
            found.add((st.st_dev, st.st_ino))
        except OSError:
            pass
        return found

    input_keys: dict = {}
    for i in inputs:
        for k in keys(i):
            input_keys.setdefault(k, []).append(i)
    pairs = []
    for o in outputs:
        near = {i for k in keys(o) for i in input_keys.get(k, ())}
        pairs += overlapping_paths([o], sorted(near))
    return pairs


def _check_size(to: str, size: int, supersample: int) -> tuple[int, int]:
    """(width, height) of the output, after the bounds on size and supersampling."""
    if not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise TaskInputError("--supersample", f"{supersample}: expected 1 to {MAX_SUPERSAMPLE} samples per pixel "
                                              "along each axis")
    if size < 2 or (to == "equirect" and size % 2):
        raise TaskInputError("--size", f"{'a panorama width must be even' if to == 'equirect' else 'too small'}: {size}")
    w, h = (size, size) if to == "fisheye" else (size, size // 2)
    what = "dome master" if to == "fisheye" else "panorama"
    if w * h > MAX_PIXELS:
        raise TaskInputError("--size", f"{size}: a {w}x{h} {what} is {w * h:,} pixels, more than the limit of "
                                       f"{MAX_PIXELS:,} (a 16384x16384 dome master, a 23170-wide panorama)")
    samples = w * h * supersample * supersample
    if samples > MAX_SAMPLES:
        raise TaskInputError("--supersample", f"{supersample} at --size {size}: {samples:,} samples, more than the "
                                              f"limit of {MAX_SAMPLES:,} (the remap keeps 8 bytes per sample)")
    return w, h


def plan_faces(faces: str, frames: Sequence[int], to: str, size: int, out: str, *, aperture: float = 180.0,
               tilt: float = 0.0, supersample: int = 1, keep_faces: bool = True,
               settings: dict[str, str] | None = None) -> StitchPlan:
    """Plan cube faces → fisheye (``to="fisheye"``, ``size`` its side), equirect (``size`` its width), or any
    other registered projection (``projections.PROJECTIONS``: ``size`` its width, ``settings`` its rig's
    other fields by name, as text).

    The faces used are those of f r b l t d whose file exists for the first frame; the
    geometry must not need another (a 220° dome tilted 60° needs ``d``, say).
    """
    frames = tuple(frames)
    if not frames:
        raise TaskInputError(faces, "no frames to stitch")
    _check_frames(frames, "--frames")
    if to not in ("fisheye", "equirect"):
        return _plan_any(faces, frames, to, size, out, aperture=aperture, tilt=tilt, supersample=supersample,
                         keep_faces=keep_faces, settings=settings)
    if settings:
        raise TaskInputError("--set", f"{to} takes its settings from --size, --aperture and --tilt")
    expect = _check_size(to, int(size), int(supersample))
    if not (math.isfinite(aperture) and 0 < aperture <= 360):
        raise TaskInputError("--aperture", f"{aperture}: expected degrees in (0, 360]")
    if not (math.isfinite(tilt) and -180 <= tilt <= 180):
        raise TaskInputError("--tilt", f"{tilt}: expected degrees in [-180, 180]")
    letters = _found_faces(faces, out, frames)
    entries = []
    checked: set[Assembly] = set()
    for frame in frames:
        paths = [os.path.abspath(expand_pattern(faces, frame, face=f)) for f in letters]
        sizes = [_spec(p) for p in paths]
        w0, h0, _ = sizes[0]
        for p, (w, h, _) in zip(paths, sizes):
            if w != h:
                raise TaskInputError(p, f"cube face is {w}x{h}, expected a square image")
            if (w, h) != (w0, h0):
                raise TaskInputError(p, f"cube face is {w}x{h}, but {paths[0]} is {w0}x{h0}")
        if to == "fisheye":
            assembly = Assembly.make("fisheye", size=int(size), aperture=float(aperture), tilt=float(tilt),
                                     supersample=int(supersample), faces=letters, face_size=w0, keep_faces=keep_faces)
        else:
            assembly = Assembly.make("equirect", width=int(size), supersample=int(supersample), faces=letters,
                                     face_size=w0, keep_faces=keep_faces)
        if assembly not in checked:  # one geometry check per distinct geometry, not per frame
            _check_geometry(assembly, w0, paths[0], faces, frame)
            checked.add(assembly)
        entries.append((frame, assembly, letters, paths, [os.path.abspath(expand_pattern(out, frame))], expect,
                        keep_faces))
    return _graph(entries, f"stitch-{to}")


def _plan_any(faces: str, frames: tuple[int, ...], to: str, size: int | None, out: str, *, aperture: float,
              tilt: float, supersample: int, keep_faces: bool, settings: dict[str, str] | None) -> StitchPlan:
    """Any registered projection: its rig from ``--size`` (the width), ``--aperture``/``--tilt`` where it has
    them, and ``--set KEY=VALUE`` for its other fields; its assembly from the rig, on the faces found."""
    import dataclasses

    from projections.proj import PROJECTIONS
    from projections.registry import UnknownName

    try:
        projection = PROJECTIONS[to]
    except UnknownName as exc:
        raise TaskInputError("--to", str(exc)) from None
    names = {f.name: f for f in dataclasses.fields(projection.rig)}
    given: dict[str, Any] = {}
    for key, text in (settings or {}).items():
        if key not in names or key in ("face_size", "faces", "keep_faces", "supersample"):
            usable = ", ".join(n for n in names if n not in ("face_size", "faces", "keep_faces", "supersample"))
            raise TaskInputError(f"--set {key}", f"{to} has no setting {key!r} (its settings: {usable})")
        given[key] = _setting(to, key, text, names[key].type)
    if size is not None and "width" in names:
        given.setdefault("width", int(size))
    for key, value in (("aperture", aperture), ("tilt", tilt)):
        if key in names:
            given.setdefault(key, float(value))
    if not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise TaskInputError("--supersample", f"{supersample}: expected 1 to {MAX_SUPERSAMPLE} samples per pixel "
                                              "along each axis")
    letters = _found_faces(faces, out, frames)
    entries = []
    checked: dict[Assembly, tuple[int, int]] = {}
    for frame in frames:
        paths = [os.path.abspath(expand_pattern(faces, frame, face=f)) for f in letters]
        sizes = [_spec(p) for p in paths]
        w0, h0, _ = sizes[0]
        for p, (w, h, _) in zip(paths, sizes):
            if (w, h) != (w0, w0):
                raise TaskInputError(p, f"cube face is {w}x{h}, expected a square {w0}x{w0} image like {paths[0]}")
        try:
            rig = projection.rig(**given, face_size=w0, supersample=int(supersample), keep_faces=keep_faces)
        except TypeError as exc:
            raise TaskInputError("--set", f"{to}: {exc}") from None
        problems = rig.validate()
        if problems:
            field_name, message = problems[0]
            option = {"width": "--size", "aperture": "--aperture", "tilt": "--tilt", "supersample": "--supersample"}
            raise TaskInputError(option.get(field_name, f"--set {field_name}"), f"{to}: {message}")
        assembly = rig.assembly()
        assembly = Assembly.make(assembly.kind, **{**dict(assembly.params), "faces": letters})
        if assembly not in checked:  # one geometry check per distinct geometry, not per frame
            expect = projection.geometry(assembly).size
            if expect[0] * expect[1] > MAX_PIXELS:
                raise TaskInputError("--size", f"a {expect[0]}x{expect[1]} {to} is more than {MAX_PIXELS:,} pixels")
            if expect[0] * expect[1] * supersample * supersample > MAX_SAMPLES:
                raise TaskInputError("--supersample", f"{supersample}: more than {MAX_SAMPLES:,} samples")
            _check_geometry(assembly, w0, paths[0], faces, frame)
            checked[assembly] = expect
        entries.append((frame, assembly, letters, paths, [os.path.abspath(expand_pattern(out, frame))],
                        checked[assembly], keep_faces))
    return _graph(entries, f"stitch-{to}")


def _found_faces(faces: str, out: str, frames: tuple[int, ...]) -> tuple[str, ...]:
    """The face letters whose files exist for the first frame, after checking both patterns."""
    _check_pattern(faces, "the faces", frames, "face")
    _check_pattern(out, "the output", frames, None)
    first = {f: expand_pattern(faces, frames[0], face=f) for f in FACES}
    letters = tuple(f for f in FACES if os.path.exists(first[f]))
    if not letters:
        raise TaskInputError(first["f"], f"no cube face found for frame {frames[0]} (looked for {', '.join(first.values())})")
    return letters


def _setting(to: str, key: str, text: str, kind) -> Any:
    """A ``--set`` value as its rig field's type (int, float, or None for 'none')."""
    kind = str(kind)
    if text.strip().lower() in ("none", "null", "") and "None" in kind:
        return None
    try:
        value = int(text) if kind.startswith("int") else float(text) if kind.startswith("float") else text
    except ValueError:
        raise TaskInputError(f"--set {key}", f"{to}: expected {kind.split(' ')[0]}, got {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise TaskInputError(f"--set {key}", f"{to}: expected a finite number, got {text!r}")
    return value


def _check_geometry(assembly: Assembly, n: int, path: str, pattern: str, frame: int) -> None:
    try:
        remap_for(assembly, n)  # the projection's map, built once per process (the task reuses it)
    except MissingFaceError as exc:
        raise TaskInputError(os.path.abspath(expand_pattern(pattern, frame, face=exc.face)), f"missing: {exc}") from None
    except ProjectionError as exc:
        raise TaskInputError(path, str(exc)) from None


def _eye_entry(frame: int, left: str, right: str, out: str, width: int | None, crop: int | None, keep: bool):
    (lw, lh, _), (rw, rh, _) = _spec(left), _spec(right)
    if (lw, lh) != (rw, rh):
        raise TaskInputError(right, f"right eye is {rw}x{rh}, left eye {left} is {lw}x{lh}")
    if crop is None and width is None:
        raise TaskInputError(left, "need the final width or the crop to cut a stereo pair")
    crop = lw - width if crop is None else crop
    width = lw - crop if width is None else width
    if crop < 0 or width < 1 or width + crop != lw:
        raise TaskInputError(left, f"eye is {lw} pixels wide, expected {width + crop} (final width {width} + crop {crop})")
    assembly = Assembly.make("stereo_crop", width=int(width), height=int(lh), crop=int(crop), keep_faces=keep)
    outs = [os.path.abspath(expand_pattern(out, frame, eye=e)) for e in ("L", "R")]
    return (frame, assembly, ("L", "R"), (left, right), outs, (int(width), int(lh)), keep)


def plan_stereo(eyes: str, frames: Sequence[int], out: str, *, width: int | None = None, crop: int | None = None,
                keep_eyes: bool = True) -> StitchPlan:
    """Plan cropping widened L/R eyes (``{eye}`` in ``eyes``) to pairs ``width`` wide, or by ``crop`` columns."""
    frames = tuple(frames)
    if not frames:
        raise TaskInputError(eyes, "no frames to crop")
    _check_frames(frames, "--frames")
    _check_pattern(eyes, "the eyes", frames, "eye")
    _check_pattern(out, "the output", frames, "eye")
    entries = [_eye_entry(f, os.path.abspath(expand_pattern(eyes, f, eye="L")),
                          os.path.abspath(expand_pattern(eyes, f, eye="R")), out, width, crop, keep_eyes)
               for f in frames]
    return _graph(entries, "stitch-stereo")


def _find_image(directory: str, image: SidecarImage, ext: str | None, sidecar: str) -> str:
    base = os.path.join(directory, image.image)
    named = f"named by {sidecar} {image.where}.image"
    exts = [ext if ext.startswith(".") else "." + ext] if ext else _IMAGE_EXTS
    for e in exts:
        if os.path.exists(base + e):
            return os.path.abspath(base + e)
    if ext:
        raise TaskInputError(os.path.abspath(base + exts[0]), f"no such file ({named})")
    raise TaskInputError(base + ".*", f"no rendered image found (looked for {' '.join(_IMAGE_EXTS)}; {named})")


def plan_stereo_sidecar(sidecar: str, out: str, *, images: str | None = None, ext: str | None = None,
                        frames: Sequence[int] | None = None, keep_eyes: bool = True) -> StitchPlan:
    """Plan the stereo crops a tgs_interp ``*.views.json`` sidecar describes (images in ``images``,
    default the sidecar's directory; Terragen's extension found unless ``ext`` is given)."""
    views = read_views_sidecar(sidecar)
    directory = images or os.path.dirname(os.path.abspath(sidecar))
    pairs = views.stereo_pairs()
    if not pairs:
        raise TaskInputError(sidecar, "names no stereo (L/R) images")
    wanted = tuple(sorted(pairs)) if frames is None else tuple(frames)
    _check_frames(wanted, "--frames")
    _check_pattern(out, "the output", wanted, "eye")
    plan = []
    for frame in wanted:
        pair = pairs.get(frame)
        if not pair or set(pair) != {"L", "R"}:
            raise TaskInputError(sidecar, f"frame {frame} has no L/R pair (views: {sorted(pair or {})})")
        left, right = pair["L"], pair["R"]
        crop_l, crop_r = left.crop or (0, 0), right.crop or (0, 0)
        crop = crop_l[0]
        if crop_l[1] != 0 or crop_r != (0, crop):
            raise TaskInputError(sidecar, f"frame {frame}: crops L {list(crop_l)} ({left.where}) and R {list(crop_r)} "
                                          f"({right.where}) are not [D, 0] and [0, D]")
        if left.final_width != right.final_width:
            raise TaskInputError(sidecar, f"frame {frame}: final_width L {left.final_width} ({left.where}) and R "
                                          f"{right.final_width} ({right.where}) differ")
        eyes = [_find_image(directory, im, ext, sidecar) for im in (left, right)]
        plan.append(_eye_entry(frame, *eyes, out, left.final_width, crop, keep_eyes))
    return _graph(plan, "stitch-stereo", extra_inputs=(os.path.abspath(sidecar),))


# --- running --------------------------------------------------------------------------------------

def run_stitch(plan: StitchPlan, *, workers: int | None = None, threads: int | None = None, progress: bool = False,
               scheduler: str | None = None, allow_constant: bool = False, client=None):
    """Run a stitch plan on a local dask cluster (or ``scheduler``, or ``client``); returns the executor's RunResult.

    Outputs are staged and verified (see the module docstring); a failure's
    message names the final file and where the bad image was kept.
    """
    from jobs.spec import MAX_THREADS, MAX_WORKERS

    from . import execute, stitch_namespace

    for name, value, limit in (("--workers", workers, MAX_WORKERS), ("--threads", threads, MAX_THREADS)):
        if value is not None and not 1 <= value <= limit:
            raise TaskInputError(name, f"{value}: expected 1 to {limit}")
    result = execute(plan.graph, root=plan.root, cluster=None, scheduler=scheduler, workers=workers, threads=threads,
                     progress=progress, allow_constant=allow_constant, client=client,
                     namespace=stitch_namespace(plan.graph))
    errors, unplaced = _promote(plan, result)
    return replace(result, errors=errors, done=tuple(t for t in result.done if t not in unplaced),
                   failed=tuple(sorted(set(result.failed) | unplaced)))


def _promote(plan: StitchPlan, result) -> tuple[dict, set[str]]:
    """Link each verified staged output into place; keep a failed one as ``<final>.bad``.

    Returns the errors (messages naming the final files) and the tasks whose
    outputs could not be put in place.
    """
    errors = dict(result.errors)
    unplaced: set[str] = set()
    failed = set(result.failed) | set(result.blocked)
    for task in plan.graph.tasks:
        finals = plan.finals.get(task.id, ())
        staged = [os.path.join(plan.root, rel) for rel in task.outputs]
        if task.id in failed:
            if task.id in errors:
                errors[task.id] = _failure(plan.root, errors[task.id], staged, finals)
            continue
        if not all(os.path.exists(s) for s in staged):
            continue
        # This run's verified outputs replace the old ones; an output skipped as already done is put
        # back only where its final file is missing (a final the user replaced by hand stays).
        if task.id in result.done:
            todo = list(zip(staged, finals))
        elif not result.interrupted:
            todo = [(s, f) for s, f in zip(staged, finals) if not os.path.exists(f)]
        else:
            todo = []
        for s, f in todo:
            try:
                if not same_file(s, f):
                    _link_into_place(s, f)
            except OSError as exc:
                unplaced.add(task.id)
                errors[task.id] = (f"{os.path.relpath(f, plan.root)}: cannot put the verified output in place "
                                   f"({exc.strerror or exc}); it is in {os.path.relpath(s, plan.root)}")
                break
    return errors, unplaced


def _failure(root: str, message: str, staged: Sequence[str], finals: Sequence[str]) -> str:
    """The failure's message naming the final files, once each new (bad) image is moved beside them."""
    kept, untouched = [], []
    for s, f in zip(staged, finals):
        message = message.replace(s, f).replace(os.path.relpath(s, root), os.path.relpath(f, root))
        if not os.path.exists(s + ".bad"):
            continue
        try:
            os.makedirs(os.path.dirname(f), exist_ok=True)
            os.replace(s + ".bad", f + ".bad")
            kept.append(os.path.basename(f) + ".bad")
        except OSError:
            kept.append(os.path.relpath(s, root) + ".bad")
        if os.path.exists(f):
            untouched.append(os.path.basename(f))
    if not kept:
        return message
    note = f"kept as {', '.join(kept)}"
    if untouched:
        note += f"; the earlier {', '.join(untouched)} " + ("is left as it was" if len(untouched) == 1 else
                                                              "are left as they were")
    return f"{message} ({note})"


def _link_into_place(staged: str, final: str) -> None:
    """Put ``staged`` at ``final`` atomically: a hard link where the file system allows, else a copy."""
    with atomic_path(final) as tmp:
        os.unlink(tmp)
        try:
            os.link(staged, tmp)
        except OSError:  # no hard links here (another device, some network shares)
            shutil.copyfile(staged, tmp)
