"""Stitching frames rendered elsewhere (Terragen, say): plan assemble tasks and run them on dask.

Everything is checked before a task runs: every input exists, the faces of a
frame share one size, the eyes of a pair match, and the geometry asks only for
faces that were rendered. A bad input is a :class:`~farm.errors.TaskInputError`
naming the file, and then nothing is written.

Example
-------
>>> p = plan_faces("renders/x.%04d.{face}.exr", (0, 1), "fisheye", 2048, "dome.%04d.exr")  # doctest: +SKIP
>>> run_stitch(p).ok                                                                      # doctest: +SKIP
True
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from typing import Sequence

from jobs.graph import Task, TaskGraph
from projections import FACES, Assembly, image_spec
from projections.errors import ProjectionError
from projections.remap import MissingFaceError, equirect_remap, fisheye_remap

from .errors import TaskInputError

__all__ = ["StitchPlan", "expand_pattern", "plan_faces", "plan_stereo", "plan_stereo_sidecar", "run_stitch"]

_FRAME = re.compile(r"%(0?\d*)d|(#+)")
_IMAGE_EXTS = (".exr", ".tif", ".tiff", ".png", ".bmp", ".jpg", ".tga")


@dataclass(frozen=True)
class StitchPlan:
    """The assemble tasks of a stitch and the directory their outputs are relative to."""

    graph: TaskGraph
    root: str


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


def _check_pattern(pattern: str, what: str, frames: Sequence[int], field: str | None) -> None:
    if len(frames) > 1 and not _FRAME.search(pattern):
        raise TaskInputError(pattern, f"{what} pattern needs a frame number (%04d or ####) for {len(frames)} frames")
    if field and "{" + field + "}" not in pattern:
        raise TaskInputError(pattern, f"{what} pattern needs {{{field}}}")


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


def _graph(entries, name: str) -> StitchPlan:
    """entries: (frame, assembly, views, inputs, outputs (absolute), expect, keep)."""
    entries = list(entries)
    outs = [o for e in entries for o in e[4]]
    if len(set(outs)) != len(outs):
        raise TaskInputError(outs[0], "output pattern gives the same file for several frames")
    root = _root(outs)
    tasks = []
    for frame, assembly, views, inputs, outputs, expect, keep in entries:
        tasks.append(Task(
            id=f"assemble.{frame:04d}", kind="assemble", frame=frame,
            params={"assembly": assembly, "views": tuple(views), "keep_inputs": bool(keep)},
            inputs=tuple(inputs), outputs=tuple(os.path.relpath(o, root) for o in outputs), expect=expect,
        ))
    return StitchPlan(TaskGraph(tuple(tasks), name=name), root)


def plan_faces(faces: str, frames: Sequence[int], to: str, size: int, out: str, *, aperture: float = 180.0,
               tilt: float = 0.0, supersample: int = 1, keep_faces: bool = True) -> StitchPlan:
    """Plan cube faces → fisheye (``to="fisheye"``, ``size`` its side) or equirect (``size`` its width).

    The faces used are those of f r b l t d whose file exists for the first frame; the
    geometry must not need another (a 220° dome tilted 60° needs ``d``, say).
    """
    frames = tuple(frames)
    if not frames:
        raise TaskInputError(faces, "no frames to stitch")
    if to not in ("fisheye", "equirect"):
        raise TaskInputError(to, "expected 'fisheye' or 'equirect'")
    if int(size) < 2 or (to == "equirect" and int(size) % 2):
        raise TaskInputError("--size", f"{'a panorama width must be even' if to == 'equirect' else 'too small'}: {size}")
    _check_pattern(faces, "the faces", frames, "face")
    _check_pattern(out, "the output", frames, None)
    first = {f: expand_pattern(faces, frames[0], face=f) for f in FACES}
    letters = tuple(f for f in FACES if os.path.exists(first[f]))
    if not letters:
        raise TaskInputError(first["f"], f"no cube face found for frame {frames[0]} (looked for {', '.join(first.values())})")
    entries = []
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
            expect = (int(size), int(size))
        else:
            assembly = Assembly.make("equirect", width=int(size), supersample=int(supersample), faces=letters,
                                     face_size=w0, keep_faces=keep_faces)
            expect = (int(size), int(size) // 2)
        _check_geometry(assembly, w0, paths[0], faces, frame)
        entries.append((frame, assembly, letters, paths, [os.path.abspath(expand_pattern(out, frame))], expect,
                        keep_faces))
    return _graph(entries, f"stitch-{to}")


def _check_geometry(assembly: Assembly, n: int, path: str, pattern: str, frame: int) -> None:
    try:
        if assembly.kind == "fisheye":
            fisheye_remap(assembly["size"], n, assembly["aperture"], assembly["tilt"], assembly["supersample"],
                          assembly["faces"])
        else:
            equirect_remap(assembly["width"], n, assembly["supersample"], assembly["faces"])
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
    _check_pattern(eyes, "the eyes", frames, "eye")
    _check_pattern(out, "the output", frames, "eye")
    entries = [_eye_entry(f, os.path.abspath(expand_pattern(eyes, f, eye="L")),
                          os.path.abspath(expand_pattern(eyes, f, eye="R")), out, width, crop, keep_eyes)
               for f in frames]
    return _graph(entries, "stitch-stereo")


def _find_image(directory: str, stem: str, ext: str | None) -> str:
    base = os.path.join(directory, stem)
    if ext:
        return os.path.abspath(base + (ext if ext.startswith(".") else "." + ext))
    for e in _IMAGE_EXTS:
        if os.path.exists(base + e):
            return os.path.abspath(base + e)
    raise TaskInputError(base + ".*", f"no rendered image found (looked for {' '.join(_IMAGE_EXTS)})")


def plan_stereo_sidecar(sidecar: str, out: str, *, images: str | None = None, ext: str | None = None,
                        frames: Sequence[int] | None = None, keep_eyes: bool = True) -> StitchPlan:
    """Plan the stereo crops a tgs_interp ``*.views.json`` sidecar describes (images in ``images``,
    default the sidecar's directory; Terragen's extension found unless ``ext`` is given)."""
    try:
        with open(sidecar, encoding="utf-8") as fh:
            data = json.load(fh)
        entries = data["images"]
    except FileNotFoundError:
        raise TaskInputError(sidecar, "no such file") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise TaskInputError(sidecar, f"not a tgs_interp views sidecar ({exc})") from None
    directory = images or os.path.dirname(os.path.abspath(sidecar))
    pairs: dict[int, dict[str, dict]] = {}
    for i, e in enumerate(entries):
        if not isinstance(e, dict) or e.get("view") not in ("L", "R"):
            continue
        try:
            pairs.setdefault(int(e["frame"]), {})[e["view"]] = e
        except (KeyError, TypeError, ValueError):
            raise TaskInputError(sidecar, f"images[{i}] has no frame number") from None
    if not pairs:
        raise TaskInputError(sidecar, "names no stereo (L/R) images")
    wanted = tuple(sorted(pairs)) if frames is None else tuple(frames)
    _check_pattern(out, "the output", wanted, "eye")
    plan = []
    for frame in wanted:
        pair = pairs.get(frame)
        if not pair or set(pair) != {"L", "R"}:
            raise TaskInputError(sidecar, f"frame {frame} has no L/R pair (views: {sorted(pair or {})})")
        left, right = pair["L"], pair["R"]
        crop_l, crop_r = left.get("crop") or [0, 0], right.get("crop") or [0, 0]
        crop = int(crop_l[0])
        if int(crop_l[1]) != 0 or tuple(map(int, crop_r)) != (0, crop):
            raise TaskInputError(sidecar, f"frame {frame}: crops L {crop_l} and R {crop_r} are not [D, 0] and [0, D]")
        width = left.get("final_width")
        plan.append(_eye_entry(frame, _find_image(directory, left["image"], ext), _find_image(directory, right["image"], ext),
                               out, None if width is None else int(width), crop, keep_eyes))
    return _graph(plan, "stitch-stereo")


def run_stitch(plan: StitchPlan, *, workers: int | None = None, threads: int | None = None, progress: bool = False,
               scheduler: str | None = None, allow_constant: bool = False, client=None):
    """Run a stitch plan on a local dask cluster (or ``scheduler``, or ``client``); returns the executor's RunResult."""
    from . import execute

    return execute(plan.graph, root=plan.root, cluster=None, scheduler=scheduler, workers=workers, threads=threads,
                   progress=progress, allow_constant=allow_constant, client=client)
