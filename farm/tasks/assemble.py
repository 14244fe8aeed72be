"""The assembly task: one frame's cube faces → dome master or panorama, or wide eyes → a stereo pair.

``task.params``: ``assembly`` (a :class:`projections.Assembly`, or its
``to_dict()``), optionally ``views`` (the input's view names, in input order;
default ``assembly["faces"]`` or ``("L", "R")``), ``passes`` (the job's
``render.passes``; without it, what the projection itself makes: colour, and
a dome's circle as alpha — ``farm stitch``'s images from elsewhere) and
``keep_inputs`` (default: the assembly's ``keep_faces``, else keep).

The views carry what the renderer gave (colour, its alpha as the terrain
coverage, depth, normals); only the passes asked for are resampled. A dome
master's alpha is its circle (the fraction of each pixel inside it), a
panorama's and a stereo eye's alpha is 1; the terrain matte is the
``coverage`` pass. ``task.inputs`` are the view images,
``task.outputs`` the assembled image (or the L and R eyes), both relative to
``root`` unless absolute. Every input is checked before anything is written;
outputs are written atomically and the inputs deleted only after all outputs
exist.
"""
from __future__ import annotations

import os
from typing import Mapping

import numpy as np

from projections import PROJECTIONS, Assembly, cube_to_projection, image_format, read_image, stereo_crop
from projections.errors import ImageIOError, ProjectionError
from projections.imageio import (
    DEFAULT_PASSES, FLOAT_EXTENSIONS, PASSES, Image, layers_of, output_format, write_frame,
)

from ..errors import TaskInputError
from .paths import input_path, output_path
from .qc import frame_qc

__all__ = ["run_assemble", "assemble_images"]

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


def _layers(images: Mapping[str, Image], paths: Mapping[str, str], wanted: list[str]) -> dict[str, dict]:
    out = {}
    for view, img in images.items():
        layers = layers_of(img)
        for p in wanted:
            if p not in layers:
                raise TaskInputError(paths[view], f"view '{view}' has no {p} pass to assemble (its channels: "
                                                  f"{' '.join(img.channels)})")
        out[view] = layers
    return out


def _stack(layers: Mapping[str, np.ndarray], wanted: list[str], shape) -> np.ndarray:
    parts = [np.asarray(layers[p], np.float32).reshape(shape + (len(PASSES[p]),)) for p in wanted]
    return np.concatenate(parts, axis=-1) if parts else np.zeros(shape + (1,), np.float32)


def _split(pixels: np.ndarray, wanted: list[str]) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for p in wanted:
        k = len(PASSES[p])
        out[p] = pixels[..., i:i + k]
        i += k
    return out


def assemble_images(assembly: Assembly, images: Mapping[str, Image], paths: Mapping[str, str] | None = None,
                    passes=DEFAULT_PASSES) -> list[dict[str, np.ndarray]]:
    """The output frames of an assembly, as pass name → pixels, from its view images.

    Examples
    --------
    >>> import numpy as np
    >>> from projections import Assembly
    >>> from projections.imageio import Image
    >>> faces = {f: Image(np.ones((4, 4, 3), np.float32), ("R", "G", "B")) for f in "frbltd"}
    >>> [{p: a.shape for p, a in out.items()} for out in assemble_images(Assembly.make("equirect", width=16), faces)]
    [{'rgb': (8, 16, 3)}]
    """
    paths = dict(paths or {v: v for v in images})
    wanted = [p for p in PASSES if p in passes and p != "alpha"]
    if assembly.kind == "stereo_crop":
        return _stereo(assembly, images, paths, wanted)
    if assembly.kind == "ods_slit":
        return _ods_slit(assembly, images, paths, wanted)
    _check_faces(images, paths, assembly.get("face_size"))
    layers = _layers(images, paths, wanted)
    faces = {v: _stack(ls, wanted, images[v].pixels.shape[:2]) for v, ls in layers.items()}
    if assembly.kind not in PROJECTIONS:
        raise TaskInputError("<params>", f"unknown assembly kind {assembly.kind!r}")
    # a projection with pixels outside its image (a dome's circle) gets that circle as its alpha
    circle = "alpha" in passes and PROJECTIONS[assembly.kind].outside
    pixels = cube_to_projection(faces, assembly, alpha="add" if circle else None)
    out = _split(pixels, wanted)
    if circle:
        out["alpha"] = pixels[..., -1:]  # the fraction of each pixel inside the dome's circle
    return [out]


def _stereo(assembly: Assembly, images: Mapping[str, Image], paths: Mapping[str, str], wanted: list[str]):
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
    layers = _layers(images, paths, wanted)
    lc, rc = stereo_crop(_stack(layers["L"], wanted, (lh, lw)), _stack(layers["R"], wanted, (lh, lw)), int(crop))
    return [_split(np.ascontiguousarray(lc), wanted), _split(np.ascontiguousarray(rc), wanted)]


def _ods_slit(assembly: Assembly, images: Mapping[str, Image], paths: Mapping[str, str], wanted: list[str]):
    """An ODS panorama from its slit tiles (projections/slit.py)."""
    from projections.ods import slit_assembly_rays
    from projections.slit import assemble_slits

    rays, strips, bands = slit_assembly_rays(assembly)
    layers = _layers(images, paths, wanted)
    tiles = {v: _stack(ls, wanted, images[v].pixels.shape[:2]) for v, ls in layers.items()}
    pixels, _ = assemble_slits(rays, strips, bands, tiles)
    return [_split(pixels, wanted)]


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
    outs = [output_path(root, o) for o in task.outputs]
    passes = tuple(params.get("passes") or _own_passes(assembly, outs))
    try:
        results = assemble_images(assembly, images, paths, passes)
    except ProjectionError as exc:
        raise TaskInputError(paths[views[0]], f"cannot assemble frame {task.frame}: {exc}") from None
    if len(results) != len(task.outputs):
        raise TaskInputError("<outputs>", f"{assembly.kind} makes {len(results)} images, the task names {len(task.outputs)}")
    source_ext = os.path.splitext(paths[views[0]])[1].lower()
    meta = {"tgs:assembly": assembly.kind, **{f"tgs:{k}": v for k, v in assembly.params
                                              if isinstance(v, (int, float)) and not isinstance(v, bool)}}
    # half-float views (the renderer's half: true) give a half-float result: no precision is invented
    half = source_ext == ".exr" and all(image_format(p) == "half" for p in paths.values())
    stats = [_frame_qc(task, assembly, layers) for layers in results]  # journaled with the frame (delivery.qc)
    written: list[str] = []
    try:
        for out, layers in zip(outs, results):
            # float views are linear light; integer views (stitched from elsewhere) are display colour already
            write_frame(out, layers, passes, meta, linear=source_ext in _FLOAT_EXTS,
                        premultiplied=_outside(assembly), half=half)
            written.append(out)
    except ImageIOError as exc:
        _remove(written)
        raise TaskInputError(exc.path, exc.message) from None
    except BaseException:
        _remove(written)  # a pair is written whole or not at all
        raise
    keep = params.get("keep_inputs", assembly.get("keep_faces", True))
    h, w = next(iter(results[0].values())).shape[:2]
    # The faces go only once the output has passed the farm's checks (farm.worker deletes them).
    return {"kind": assembly.kind, "size": [int(w), int(h)], "delete": [] if keep else list(paths.values()),
            "qc": stats[0] if len(stats) == 1 else stats}


def _frame_qc(task, assembly: Assembly, layers: Mapping[str, np.ndarray]) -> dict:
    """``frame_stats`` of one assembled image, over its pixels inside the projection (a dome's circle)."""
    from delivery.qc import inside_mask, layout_assembly

    rgb = layers["rgb"] if "rgb" in layers else next(iter(layers.values()))
    mask = None
    if _outside(assembly):
        mask = inside_mask(layout_assembly(assembly, rgb.shape[:2]), rgb.shape[:2])
    return frame_qc(task, rgb, mask)


def _own_passes(assembly: Assembly, outs: list[str]) -> tuple[str, ...]:
    """Without a job's passes: colour, and a dome's circle as alpha where the output format has one."""
    try:
        mattes = min(output_format(o).mattes for o in outs) if outs else 0
    except ImageIOError as exc:
        raise TaskInputError(exc.path, exc.message) from None
    return DEFAULT_PASSES if _outside(assembly) and mattes else ("rgb",)


def _outside(assembly: Assembly) -> bool:
    """Whether the assembly's projection leaves pixels outside its image (a dome's circle)."""
    return assembly.kind in PROJECTIONS and PROJECTIONS[assembly.kind].outside


def _remove(paths: list[str]) -> None:
    for w in paths:
        if os.path.exists(w):
            os.unlink(w)
