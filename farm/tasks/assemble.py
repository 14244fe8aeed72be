"""The assembly task: one frame's cube faces → dome master or panorama, or wide eyes → a stereo pair.

``task.params``: ``assembly`` (a :class:`projections.Assembly`, or its
``to_dict()``), optionally ``views`` (the input's view names, in input order;
default ``assembly["faces"]`` or ``("L", "R")``) and ``keep_inputs`` (default:
the assembly's ``keep_faces``, else keep). ``task.inputs`` are the view images,
``task.outputs`` the assembled image (or the L and R eyes), both relative to
``root`` unless absolute. Every input is checked before anything is written;
outputs are written atomically and the inputs deleted only after all outputs
exist.
"""
from __future__ import annotations

import os
from typing import Mapping

import numpy as np

from projections import (
    Assembly, cube_to_equirect, cube_to_fisheye, has_alpha, image_format, read_image, stereo_crop, write_image,
)
from projections.errors import ProjectionError
from projections.imageio import FLOAT_EXTENSIONS, Image

from ..errors import TaskInputError
from .paths import input_path, output_path

__all__ = ["run_assemble", "assemble_images"]

_INTEGER_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tga", ".ppm", ".tif", ".tiff"}
_FLOAT_EXTS = set(FLOAT_EXTENSIONS)


def _assembly(params: Mapping) -> Assembly:
    a = params.get("assembly")
    if isinstance(a, Assembly):
        return a
    if isinstance(a, Mapping):
        return Assembly.from_dict(a)
    raise TaskInputError("<params>", f"an assemble task needs params['assembly'], got {a!r}")


def _read(path: str, view: str) -> Image:
    try:
        return read_image(path)
    except ProjectionError as exc:
        raise TaskInputError(path, f"view '{view}': {getattr(exc, 'message', exc)}") from None


def _check_faces(images: Mapping[str, Image], paths: Mapping[str, str], face_size: int | None) -> None:
    first = next(iter(images))
    ref = images[first]
    for view, img in images.items():
        h, w = img.pixels.shape[:2]
        if h != w:
            raise TaskInputError(paths[view], f"cube face '{view}' is {w}x{h}, expected a square image")
        if face_size is not None and w != face_size:
            raise TaskInputError(paths[view], f"cube face '{view}' is {w}x{h}, expected {face_size}x{face_size}")
        if img.pixels.shape != ref.pixels.shape:
            rh, rw, rc = ref.pixels.shape
            raise TaskInputError(paths[view], f"cube face '{view}' is {w}x{h} with {img.pixels.shape[2]} channels, "
                                              f"face '{first}' ({paths[first]}) is {rw}x{rh} with {rc}")
        if img.channels != ref.channels:
            raise TaskInputError(paths[view], f"cube face '{view}' has channels {img.channels}, face '{first}' has {ref.channels}")


def assemble_images(assembly: Assembly, images: Mapping[str, Image], paths: Mapping[str, str] | None = None
                    ) -> list[tuple[np.ndarray, tuple[str, ...]]]:
    """The output images (pixels, channel names) of an assembly from its view images.

    Examples
    --------
    >>> import numpy as np
    >>> from projections import Assembly
    >>> from projections.imageio import Image
    >>> faces = {f: Image(np.ones((4, 4, 3), np.float32), ("R", "G", "B")) for f in "frbltd"}
    >>> [(p.shape, c) for p, c in assemble_images(Assembly.make("equirect", width=16), faces)]
    [((8, 16, 3), ('R', 'G', 'B'))]
    """
    paths = dict(paths or {v: v for v in images})
    if assembly.kind == "stereo_crop":
        return _stereo(assembly, images, paths)
    _check_faces(images, paths, assembly.get("face_size"))
    channels = next(iter(images.values())).channels
    faces = {v: img.pixels for v, img in images.items()}
    ss = int(assembly.get("supersample", 1))
    if assembly.kind == "fisheye":
        alpha = has_alpha(channels)
        pixels = cube_to_fisheye(faces, int(assembly["size"]), float(assembly.get("aperture", 180.0)),
                                 float(assembly.get("tilt", 0.0)), ss, alpha=None if alpha else "add")
        return [(pixels, channels if alpha else channels + ("A",))]
    if assembly.kind == "equirect":
        return [(cube_to_equirect(faces, int(assembly["width"]), ss), channels)]
    raise TaskInputError("<params>", f"unknown assembly kind {assembly.kind!r}")


def _stereo(assembly: Assembly, images: Mapping[str, Image], paths: Mapping[str, str]):
    if set(images) != {"L", "R"}:
        raise TaskInputError("<params>", f"a stereo crop needs views L and R, got {sorted(images)}")
    left, right = images["L"], images["R"]
    lh, lw = left.pixels.shape[:2]
    if left.pixels.shape != right.pixels.shape:
        rh, rw = right.pixels.shape[:2]
        raise TaskInputError(paths["R"], f"right eye is {rw}x{rh} ({right.pixels.shape[2]} channels), "
                                         f"left eye {paths['L']} is {lw}x{lh} ({left.pixels.shape[2]})")
    height = assembly.get("height")
    if height is not None and lh != height:
        raise TaskInputError(paths["L"], f"eye is {lw}x{lh}, expected a height of {height}")
    width = assembly.get("width")
    crop = assembly.get("crop")
    if crop is None:
        if width is None:
            raise TaskInputError("<params>", "a stereo crop needs the final width or the crop")
        crop = lw - int(width)
    if width is not None and lw != int(width) + int(crop):
        raise TaskInputError(paths["L"], f"eye is {lw} pixels wide, expected {int(width) + int(crop)} "
                                         f"(final width {width} + crop {crop})")
    if not 0 <= crop < lw:
        raise TaskInputError(paths["L"], f"eye is {lw} pixels wide, narrower than the final width {width}")
    lc, rc = stereo_crop(left.pixels, right.pixels, int(crop))
    return [(np.ascontiguousarray(lc), left.channels), (np.ascontiguousarray(rc), right.channels)]


def _views(params: Mapping, assembly: Assembly, n: int) -> tuple[str, ...]:
    views = params.get("views")
    if views is None:
        views = ("L", "R") if assembly.kind == "stereo_crop" else assembly.get("faces")
    views = tuple(views or ())
    if len(views) != n:
        raise TaskInputError("<params>", f"{n} inputs but views {views}")
    return views


def run_assemble(task, root: str) -> dict:
    """Run one assemble task (see the module docstring); returns small metadata.

    Examples
    --------
    >>> result = run_assemble(task, "/jobs/flight")            # doctest: +SKIP
    >>> result["size"]                                         # doctest: +SKIP
    [2048, 2048]
    """
    params = task.params
    assembly = _assembly(params)
    views = _views(params, assembly, len(task.inputs))
    paths = {v: input_path(root, p) for v, p in zip(views, task.inputs)}
    missing = [(v, p) for v, p in paths.items() if not os.path.exists(p)]
    if missing:
        v, p = missing[0]
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise TaskInputError(p, f"view '{v}' is missing{more}")
    images = {v: _read(p, v) for v, p in paths.items()}
    try:
        results = assemble_images(assembly, images, paths)
    except ProjectionError as exc:
        raise TaskInputError(paths[views[0]], f"cannot assemble frame {task.frame}: {exc}") from None
    if len(results) != len(task.outputs):
        raise TaskInputError("<outputs>", f"{assembly.kind} makes {len(results)} images, the task names {len(task.outputs)}")
    outs = [output_path(root, o) for o in task.outputs]
    source_ext = os.path.splitext(paths[views[0]])[1].lower()
    meta = {"tgs:assembly": assembly.kind, **{f"tgs:{k}": v for k, v in assembly.params
                                              if isinstance(v, (int, float)) and not isinstance(v, bool)}}
    # half-float views (the renderer's half: true) give a half-float result: no precision is invented
    half = source_ext == ".exr" and all(image_format(p) == "half" for p in paths.values())
    written: list[str] = []
    try:
        for out, (pixels, channels) in zip(outs, results):
            ext = os.path.splitext(out)[1].lower()
            # linear float renders going to an 8/16-bit file get the sRGB transfer, as renderers do
            encode = ext in _INTEGER_EXTS and source_ext in _FLOAT_EXTS
            write_image(out, pixels, channels, meta, encode_srgb=encode, half=half and ext == ".exr")
            written.append(out)
    except BaseException:
        for w in written:  # a pair is written whole or not at all
            if os.path.exists(w):
                os.unlink(w)
        raise
    keep = params.get("keep_inputs", assembly.get("keep_faces", True))
    h, w = results[0][0].shape[:2]
    # The faces go only once the output has passed the farm's checks (farm.worker deletes them).
    return {"kind": assembly.kind, "size": [int(w), int(h)], "delete": [] if keep else list(paths.values())}
