"""tgs_interp as a library: tweens, views and split scripts from one keyframe script.

:func:`plan_interp` is pure (script in, scripts and image list out);
:func:`write_interp` writes them atomically; :func:`tgs_interp` does both.
Lengths given to the options (eye separation, height offset, zero-parallax
distance) are in the script's terrain units; the sidecar gives positions in
metres too, using ``spacing``.

Example
-------
>>> from tgs.script import parse_script
>>> s = parse_script('InitAnim "a", 1\\nCamPos 0 0 5\\nFRend\\nCamPos 4 0 5\\nFRend\\n', "fly.tgs")
>>> r = plan_interp(s, InterpOptions(tweens=3))
>>> [im.state.position[0] for im in r.images]
[0.0, 1.0, 2.0, 3.0, 4.0]
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

from projections.camera import fov_to_zoom
from projections.files import overlapping_paths

from .errors import TgsError, TgsWarning, TgsWriteError
from .keyframes import interpolate_path, keys_from_states, tween_frames
from .limits import MAX_IMAGES, check_frame_number
from .options import InterpOptions
from .outputs import write_all
from .sidecar import sidecar, sidecar_name, sidecar_text
from .script import Script, read_script
from .state import FrameState, script_from_states
from .views import (cube_faces, exact_zero_parallax, face_angles, is_cube_view_script, rig_basis, stereo_positions,
                    stereo_widen, view_angles)

__all__ = ["InterpOptions", "Image", "InterpResult", "plan_interp", "render_outputs", "write_interp", "tgs_interp",
           "script_stem", "image_base"]

#: Characters that end a directory or a name part in an InitAnim base (no separator is added after them).
_SEPARATORS = "\\/._-"


@dataclass(frozen=True)
class Image:
    """One image that Terragen will render.

    ``state`` is what the script sets for it (terrain units; ``state.frame`` is
    the script's frame number, the N of ``Terragen.exe ... -s script N``);
    ``frame`` is the animation frame; ``view`` is None, ``L``/``R`` or a face
    letter; ``crop`` is (left, right) columns to drop after rendering;
    ``render_width`` the width to render at when it differs from the final one.
    """

    frame: int
    view: str | None
    state: FrameState
    script: str
    crop: tuple[int, int] | None = None
    render_width: int | None = None
    zero_parallax: float | None = None

    @property
    def path(self) -> str:
        """Where Terragen writes the image, without its extension: InitAnim base + 4-digit frame."""
        return f"{self.state.base}{self.state.frame:04d}"

    @property
    def name(self) -> str:
        """The image's file name without its extension (the base's directory, ``\\`` or ``/``, left off)."""
        return self.path.replace("\\", "/").rsplit("/", 1)[-1]


@dataclass(frozen=True)
class InterpResult:
    """Scripts to write (file name → Script), the images they render, and the sidecar."""

    scripts: dict[str, Script]
    images: tuple[Image, ...]
    sidecar: dict
    stem: str


def script_stem(file: str | None) -> str:
    """The input's name without ``.tgs`` (any case)."""
    name = Path(file or "script").name
    return name[:-4] if name.lower().endswith(".tgs") else name


def image_base(base: str | None, stem: str, view: str | None = None, prefix: str = "") -> str:
    """The InitAnim base of an output image: the script's own base, plus the view when there is one.

    The script's directory and name are kept (Terragen appends the frame
    number); only a view (eye or face) is added, after a ``.`` unless the
    base already ends in a separator. A script without InitAnim uses
    ``<stem>.``. ``prefix`` goes first.

    >>> image_base("C:\\\\myskybox", "quadropolis"), image_base("C:\\\\myskybox", "quadropolis", "f")
    ('C:\\\\myskybox', 'C:\\\\myskybox.f.')
    >>> image_base(None, "flight", "L"), image_base("renders/", "flight", "t", "D:/")
    ('flight.L.', 'D:/renders/t.')
    """
    b = f"{stem}." if base is None else base
    if view:
        b = f"{b}{view}." if not b or b[-1] in _SEPARATORS else f"{b}.{view}."
    return prefix + b


def _zoom(fov: float) -> float:
    # 12 significant digits: zoom 1 stays 1 after the fov round trip (1.0000000000000002 otherwise)
    return float(f"{fov_to_zoom(fov):.12g}")


def _views(key, opts: InterpOptions, no_position: bool):
    """[(view, state-like dict, crop, render_width, zero_parallax)] for one interpolated key (terrain units)."""
    pos = None if no_position else (key.position[0], key.position[1], key.position[2] + opts.height)
    base = dict(exposure=key.exposure, sun=key.sun, cloud_pos=key.cloud_pos, cloud_vel=key.cloud_vel)
    zoom = _zoom(key.fov)
    rig = rig_basis(key.heading, key.pitch, key.bank, opts.pitch_offset)
    if opts.cube is not None:
        out = []
        # With -p the rig itself is pitched: the dome's axis is the rig's own up, so the faces
        # a 5-face rig keeps are those of an untilted dome in the rig's frame (d is dropped).
        for face in cube_faces(opts.cube):
            h, p, b = face_angles(key.heading, key.pitch, key.bank, face, opts.pitch_offset)
            out.append((face, dict(base, position=pos, heading=h, pitch=p, bank=b, zoom=1.0), None, None, None))
        return out
    if opts.pitch_offset:
        h, p, b = view_angles(rig, "f")
    else:
        h, p, b = key.heading, key.pitch, key.bank
    if opts.eye_separation is None:
        return [(None, dict(base, position=pos, heading=h, pitch=p, bank=b, zoom=zoom), None, None, None)]
    left, right = stereo_positions(pos, rig, opts.eye_separation)
    crop_l = crop_r = width = zp = None
    if opts.width is not None:
        width, wide, d = stereo_widen(opts.width, key.fov, opts.eye_separation, opts.zero_parallax)
        zoom = _zoom(wide)
        crop_l, crop_r = (d, 0), (0, d)
        zp = exact_zero_parallax(opts.width, key.fov, d, opts.eye_separation)
    return [("L", dict(base, position=left, heading=h, pitch=p, bank=b, zoom=zoom), crop_l, width, zp),
            ("R", dict(base, position=right, heading=h, pitch=p, bank=b, zoom=zoom), crop_r, width, zp)]


def _views_per_frame(opts: InterpOptions) -> int:
    if opts.cube is not None:
        return len(cube_faces(opts.cube))
    return 2 if opts.eye_separation is not None else 1


def _check_skybox(states, opts: InterpOptions, file) -> None:
    """Refuse to tween (and warn about cubes of) a script whose frames are cube views of one place."""
    if not is_cube_view_script(states):
        return
    what = (f"its {len(states)} frames are the cube views of one camera position (a skybox script)")
    if opts.tweens and not opts.force_tween:
        raise TgsError(file, None,
                       f"{what}: tweening them (-n {opts.tweens}) would render views between the faces that belong "
                       "to no face; use -n 0 to keep the views as they are, or --force-tween to tween anyway")
    if opts.cube is not None:
        warnings.warn(TgsWarning(f"{file or 'script'}: {what}; -c {opts.cube} renders a whole cube around each "
                                 "of them: for one cube, give a single keyframe"), stacklevel=3)


def plan_interp(script: Script, options: InterpOptions = InterpOptions()) -> InterpResult:
    """Plan the output scripts of tgs_interp for a parsed script (no I/O).

    Every size is checked before anything is built: the frames the tweens
    make, frame numbers, and the images (frames × views) are bounded by
    :mod:`tgs.limits`.

    Raises
    ------
    TgsError
        Options that are out of range or do not go together, a script without
        FRend, fewer than two keyframes to tween, too many frames or images, a
        skybox script to tween (without ``force_tween``), or stereo/height
        offsets for a script that never places its camera.
    """
    opts = options
    opts.validate()
    file = script.file
    states = script.states()
    if not states:
        raise TgsError(file, None, "the script has no FRend, so there are no keyframes to work from")
    if opts.tweens > 0 and len(states) < 2:
        raise TgsError(file, None,
                       f"tweening (-n {opts.tweens}) needs at least 2 keyframes (FRend), the script has 1; "
                       "use -n 0 for views of a single frame")
    n_frames = (len(states) - 1) * (opts.tweens + 1) + 1
    n_images = n_frames * _views_per_frame(opts)
    if n_images > MAX_IMAGES:
        raise TgsError(file, None,
                       f"{len(states)} keyframes with -n {opts.tweens} give {n_frames} frames and {n_images} images; "
                       f"one run is limited to {MAX_IMAGES} images: use fewer tweens or split the script")
    if opts.split == 0 and _views_per_frame(opts) > 1:
        # one script numbers its images one after another, past the last animation frame
        check_frame_number(states[0].frame + n_images - 1, f"-f 0 numbers its {n_images} images up to frame",
                           file)
    _check_skybox(states, opts, file)
    no_position = all(s.position is None for s in states)
    if no_position and (opts.eye_separation is not None or opts.height):
        raise TgsError(file, None,
                       "the script never sets the camera position (CamPos), so -s and -z cannot move it")
    if no_position:
        states = [replace(s, position=(0.0, 0.0, 0.0)) for s in states]
    keys = keys_from_states(states, 1.0, int(opts.tweens), file)
    frames = tween_frames(keys)
    path = interpolate_path(keys, frames, method=opts.interp, constant_speed=opts.constant_speed)
    if opts.tweens:
        # Terragen moves clouds by CloudVel every frame: keep their travel between keyframes as it was.
        path = [k if k.cloud_vel is None else replace(k, cloud_vel=(k.cloud_vel[0] / (opts.tweens + 1),
                                                                    k.cloud_vel[1])) for k in path]

    stem = script_stem(file)
    start = keys[0].frame
    # each frame keeps the InitAnim base of the keyframe it follows
    bases = [states[min((k.frame - start) // (opts.tweens + 1), len(states) - 1)].base for k in path]
    per_frame = [(k.frame, b, _views(k, opts, no_position)) for k, b in zip(path, bases)]
    if opts.width is not None:
        crops = {v[2][0] + v[2][1] for _, _, vs in per_frame for v in vs}
        if len(crops) > 1:
            raise TgsError(file, None,
                           f"the zoom changes along the path, so the stereo widening changes from frame to frame "
                           f"({min(crops)} to {max(crops)} columns) but Terragen renders one image size per "
                           "world: keep the zoom constant or leave out --width/--zero-parallax")

    images = _images(per_frame, opts, stem, frames[0])
    _check_unique_images(images, file)

    source_name = (Path(file).name if file else "a script").replace("\r", " ").replace("\n", " ")
    header = [f" written by tgs_interp from {source_name}: "
              f"{len(keys)} keyframes, {opts.tweens} tweens, {opts.interp}"
              + (f", cube {opts.cube}" if opts.cube else "") + (f", stereo {opts.eye_separation}" if
                                                               opts.eye_separation else "")]
    if opts.cube:
        header.append(" cube faces: render square images (zoom 1 = 90 degrees)")
    if opts.width is not None:
        header.append(f" stereo: render {images[0].render_width} pixels wide, then crop {sum(images[0].crop)}"
                      " columns (see the .views.json sidecar)")
    grouped: dict[str, list[FrameState]] = {}
    for im in images:
        grouped.setdefault(im.script, []).append(im.state)
    scripts = {name: script_from_states(sts, header=header) for name, sts in grouped.items()}
    return InterpResult(scripts, tuple(images), sidecar(images, opts, file, stem, no_position), stem)


def _images(per_frame, opts: InterpOptions, stem: str, first: int) -> list[Image]:
    """Each view of each frame as the image a script renders: script name, InitAnim base, script frame."""
    images: list[Image] = []
    counter = first
    for frame, user_base, vs in per_frame:
        for view, st, crop, rwidth, zp in vs:
            vpart = f"{view}." if view else ""
            if opts.split == 0:
                # one script: Terragen numbers the images in order, so views share the script's base
                name, base = f"{stem}.interp.tgs", image_base(user_base, stem, None, opts.image_prefix)
                sframe = frame if view is None else counter
                counter += 1
            elif opts.split == 1:
                name = f"{stem}.{frame:04d}.{vpart}tgs"
                base, sframe = image_base(user_base, stem, view, opts.image_prefix), frame
            else:
                name, base, sframe = f"{stem}.{vpart}tgs", image_base(user_base, stem, view, opts.image_prefix), frame
            images.append(Image(frame, view, FrameState(frame=sframe, base=base, **st), name, crop, rwidth, zp))
    return images


def _check_unique_images(images, file) -> None:
    # Windows (Terragen's home) does not tell names apart by case
    seen: dict[str, Image] = {}
    for im in images:
        key = im.path.casefold()
        if key in seen:
            raise TgsError(file, None,
                           f"two images would both be written as {im.path!r} (frames {seen[key].frame} and "
                           f"{im.frame}): give InitAnim bases that differ by more than digits")
        seen[key] = im


def render_outputs(result: InterpResult) -> dict[str, tuple[str, str]]:
    """Every output file's text and line end, in memory: ``{name: (text, newline)}`` (scripts CRLF, sidecar LF).

    Raises :class:`TgsWriteError` when a script or the sidecar cannot be
    written as text (so nothing is written at all).
    """
    out: dict[str, tuple[str, str]] = {}
    for name, script in result.scripts.items():
        try:
            out[name] = (script.to_text(), "\r\n")
        except TgsWriteError as exc:
            raise TgsWriteError(name, exc.line, exc.message) from None
    try:
        side = sidecar_text(result.sidecar)
    except (TypeError, ValueError) as exc:
        raise TgsWriteError(sidecar_name(result.stem), None, f"the sidecar cannot be written as JSON: {exc}") from None
    out[sidecar_name(result.stem)] = (side, "\n")
    return out


def write_interp(result: InterpResult, outdir: str | os.PathLike = ".") -> list[Path]:
    """Write the scripts (CRLF) and ``<stem>.views.json``, all or nothing; returns the paths.

    Every text is made in memory first; then each file is written atomically.
    When one cannot be written, the files this call wrote are removed and the
    ones it replaced are restored (:func:`tgs.outputs.write_all`), so a sidecar
    always matches the scripts beside it.

    Raises
    ------
    TgsWriteError
        The output directory is a file, an output is the input script, or a
        file cannot be written.
    """
    outdir = Path(outdir)
    texts = render_outputs(result)
    if outdir.exists() and not outdir.is_dir():
        raise TgsWriteError(str(outdir), None, "the output path is not a directory")
    source = result.sidecar.get("source")
    targets = {outdir / name: content for name, content in texts.items()}
    if source:
        clash = overlapping_paths(targets, [source])
        if clash:
            raise TgsWriteError(clash[0][0], None,
                                "would overwrite the input script; give another directory with -o")
    return [Path(p) for p in write_all(targets)]


def tgs_interp(path: str | os.PathLike, outdir: str | os.PathLike = ".",
               options: InterpOptions = InterpOptions()) -> InterpResult:
    """Read ``path``, plan and write tgs_interp's outputs into ``outdir``.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp(); p = os.path.join(d, "fly.tgs")
    >>> _ = open(p, "w").write('CamPos 0 0 5\\nFRend\\nCamPos 4 0 5\\nFRend\\n')
    >>> r = tgs_interp(p, d, InterpOptions(tweens=1, cube=6, split=6))
    >>> sorted(r.scripts)
    ['fly.b.tgs', 'fly.d.tgs', 'fly.f.tgs', 'fly.l.tgs', 'fly.r.tgs', 'fly.t.tgs']
    """
    result = plan_interp(read_script(path), options)
    write_interp(result, outdir)
    return result
