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

import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

from projections.camera import fov_to_zoom, zoom_to_fov

from .errors import TgsError, TgsWriteError
from .keyframes import interpolate_path, keys_from_states, tween_frames
from .script import Script, read_script, write_text_atomic
from .state import FrameState, script_from_states
from .views import cube_faces, exact_zero_parallax, face_angles, rig_basis, stereo_positions, stereo_widen, view_angles

__all__ = ["InterpOptions", "Image", "InterpResult", "plan_interp", "write_interp", "tgs_interp", "script_stem"]

SPLIT_MODES = (0, 1, 2, 6)


@dataclass(frozen=True)
class InterpOptions:
    """tgs_interp's options (the original's -n -c -s -p -f -z and ours).

    ``tweens`` frames between keyframes; ``cube`` 5 or 6 faces; ``eye_separation``
    for stereo pairs; ``pitch_offset`` pitches the rig's nose down (degrees);
    ``split`` 0/1/2/6; ``height`` is added to every camera z; ``width`` and
    ``zero_parallax`` widen the stereo eyes for the later crop; ``interp``
    "spline" or "linear"; ``constant_speed`` reparameterises by arc length;
    ``spacing`` metres per terrain unit (sidecar only); ``image_prefix`` is put
    before every InitAnim base name (a directory for the images, say).
    """

    tweens: int = 1
    cube: int | None = None
    eye_separation: float | None = None
    pitch_offset: float = 0.0
    split: int = 0
    height: float = 0.0
    width: int | None = None
    zero_parallax: float | None = None
    interp: str = "spline"
    constant_speed: bool = False
    spacing: float = 30.0
    image_prefix: str = ""

    def validate(self) -> None:
        """Raise :class:`TgsError` for options that do not go together."""
        if int(self.tweens) != self.tweens or self.tweens < 0:
            raise TgsError(f"-n: tweens must be a whole number ≥ 0, got {self.tweens}")
        if self.cube not in (None, 5, 6):
            raise TgsError(f"-c: cube views must be 5 or 6, got {self.cube}")
        if self.eye_separation is not None and not (self.eye_separation > 0 and math.isfinite(self.eye_separation)):
            raise TgsError(f"-s: eye separation must be a positive distance, got {self.eye_separation}")
        if self.cube is not None and self.eye_separation is not None:
            raise TgsError("-c and -s cannot be combined: parallel stereo cubes do not make a correct stereo dome")
        if self.split not in SPLIT_MODES:
            raise TgsError(f"-f: split mode must be one of 0, 1, 2, 6, got {self.split}")
        if self.split == 2 and self.eye_separation is None:
            raise TgsError("-f 2 writes one file per eye and needs stereo pairs (-s)")
        if self.split == 6 and self.cube is None:
            raise TgsError("-f 6 writes one file per cube face and needs cube views (-c 5 or -c 6)")
        if (self.width is None) != (self.zero_parallax is None):
            raise TgsError("--width and --zero-parallax go together (stereo widening needs both)")
        if self.width is not None and self.eye_separation is None:
            raise TgsError("--width/--zero-parallax widen stereo pairs and need -s")
        if self.width is not None and self.width < 1:
            raise TgsError(f"--width must be a positive number of pixels, got {self.width}")
        if self.zero_parallax is not None and not self.zero_parallax > 0:
            raise TgsError(f"--zero-parallax must be a positive distance, got {self.zero_parallax}")
        if self.interp not in ("spline", "linear"):
            raise TgsError(f"--interp must be 'spline' or 'linear', got {self.interp!r}")
        if not (self.spacing > 0 and math.isfinite(self.spacing)):
            raise TgsError(f"--spacing must be a positive number of metres, got {self.spacing}")
        for name in ("pitch_offset", "height"):
            if not math.isfinite(getattr(self, name)):
                raise TgsError(f"{name} must be a finite number")
        if '"' in self.image_prefix:
            raise TgsError("the image prefix cannot contain double quotes")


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
    def name(self) -> str:
        """The image name Terragen writes, without its extension: base + 4-digit frame."""
        return f"{self.state.base}{self.state.frame:04d}"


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


def plan_interp(script: Script, options: InterpOptions = InterpOptions()) -> InterpResult:
    """Plan the output scripts of tgs_interp for a parsed script (no I/O).

    Raises
    ------
    TgsError
        Options that do not go together, a script without FRend, fewer than two
        keyframes to tween, or stereo/height offsets for a script that never
        places its camera.
    """
    opts = options
    opts.validate()
    file = script.file
    states = script.states()
    if not states:
        raise TgsError("the script has no FRend, so there are no keyframes to work from", file)
    if opts.tweens > 0 and len(states) < 2:
        raise TgsError(f"tweening (-n {opts.tweens}) needs at least 2 keyframes (FRend), the script has 1; "
                       "use -n 0 for views of a single frame", file)
    no_position = all(s.position is None for s in states)
    if no_position and (opts.eye_separation is not None or opts.height):
        raise TgsError("the script never sets the camera position (CamPos), so -s and -z cannot move it", file)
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
    per_frame = [(k.frame, _views(k, opts, no_position)) for k in path]
    if opts.width is not None:
        crops = {v[2][0] + v[2][1] for _, vs in per_frame for v in vs}
        if len(crops) > 1:
            raise TgsError(f"the zoom changes along the path, so the stereo widening changes from frame to frame "
                           f"({min(crops)} to {max(crops)} columns) but Terragen renders one image size per "
                           "world: keep the zoom constant or leave out --width/--zero-parallax", file)

    images: list[Image] = []
    counter = frames[0]
    for frame, vs in per_frame:
        for view, st, crop, rwidth, zp in vs:
            vpart = f"{view}." if view else ""
            if opts.split == 0:
                name, base, sframe = f"{stem}.tgs", f"{opts.image_prefix}{stem}.", counter
                if view is None:
                    sframe = frame
                counter += 1
            elif opts.split == 1:
                name = f"{stem}.{frame:04d}.{vpart}tgs"
                base, sframe = f"{opts.image_prefix}{stem}.{vpart}", frame
            else:
                name, base, sframe = f"{stem}.{vpart}tgs", f"{opts.image_prefix}{stem}.{vpart}", frame
            images.append(Image(frame, view, FrameState(frame=sframe, base=base, **st), name, crop, rwidth, zp))

    header = [f" written by tgs_interp from {Path(file).name if file else 'a script'}: "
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
    return InterpResult(scripts, tuple(images), _sidecar(images, opts, file, stem, no_position), stem)


def _num(x: float | None):
    return None if x is None or not math.isfinite(x) else x


def _sidecar(images, opts: InterpOptions, file, stem, no_position) -> dict:
    out = []
    for im in images:
        s = im.state
        cam = {
            "position_m": None if no_position else [v * opts.spacing for v in s.position],
            "position_tu": None if no_position else list(s.position),
            "heading": s.heading, "pitch": s.pitch, "bank": s.bank,
            "fov": zoom_to_fov(s.zoom), "zoom": s.zoom,
        }
        out.append({
            "image": im.name, "script": im.script, "script_frame": s.frame, "frame": im.frame, "view": im.view,
            "camera": cam, "render_width": im.render_width, "final_width": opts.width if im.crop else None,
            "crop": list(im.crop) if im.crop else None, "zero_parallax_tu": _num(im.zero_parallax),
        })
    return {
        "source": str(file) if file else None, "stem": stem, "spacing": opts.spacing,
        "options": {"tweens": opts.tweens, "cube": opts.cube, "eye_separation": opts.eye_separation,
                    "pitch_offset": opts.pitch_offset, "split": opts.split, "height": opts.height,
                    "width": opts.width, "zero_parallax": opts.zero_parallax, "interp": opts.interp,
                    "constant_speed": opts.constant_speed},
        "notes": "positions: metres (position_m) and terrain units (position_tu); image names lack Terragen's "
                 "extension; crop is [left, right] columns to drop after rendering",
        "images": out,
    }


def write_interp(result: InterpResult, outdir: str | os.PathLike = ".") -> list[Path]:
    """Write the scripts (CRLF) and ``<stem>.views.json``, each atomically; returns the paths."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise TgsWriteError(f"cannot create the output directory: {e.strerror or e}", str(outdir)) from None
    if not outdir.is_dir():
        raise TgsWriteError("the output path is not a directory", str(outdir))
    source = result.sidecar.get("source")
    for name in result.scripts:
        if source and (outdir / name).resolve() == Path(source).resolve():
            raise TgsWriteError("would overwrite the input script with its interpolation; give another "
                                "directory with -o", str(outdir / name))
    written = []
    for name, script in result.scripts.items():
        p = outdir / name
        write_text_atomic(p, script.to_text())
        written.append(p)
    p = outdir / f"{result.stem}.views.json"
    write_text_atomic(p, json.dumps(result.sidecar, indent=1, allow_nan=False) + "\n", newline="\n")
    written.append(p)
    return written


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
