"""What the studio writes into its folder, and what it reads back: strokes, cameras, terrain, image, spec, .tgs.

Every file goes through the atomic writer (``projections.files``) under a name that
:func:`safe_path` has checked stays inside the folder. The stroke files and camera
files are what ``farm terrain sketch`` reads; the spec's terrain is the ``sketch``
source over the same base, so ``farm run`` rebuilds the very terrain the page shows.

Example
-------
>>> safe_path("/tmp/out", "valley", ".yaml")
'/tmp/out/valley.yaml'
>>> safe_path("/tmp/out", "../x", ".yaml")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
studio.errors.SaveNameError: name: '../x': ...
"""
from __future__ import annotations

import os
import re
import shlex
from dataclasses import replace

import yaml

from projections.files import atomic_write_bytes, atomic_write_text
from terrain.morph_sources import SketchCamera

from .errors import SaveNameError, StudioInputError
from .session import Session, key_json

__all__ = ["safe_path", "save", "SAVE_KINDS", "import_tgs", "import_spec", "stroke_yaml", "stroke_svg",
           "camera_yaml", "spec_yaml", "tgs_text", "replay_commands"]

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,79}")
SAVE_KINDS = ("strokes", "terrain", "image", "spec", "tgs")
_SVG_COLOUR = {"mountain": "#7a4a21", "river": "#1e64d2", "valley": "#2e7d32", "smooth": "#888888"}


def safe_path(folder: str, name: str, ext: str) -> str:
    """``folder/name + ext`` for a plain name (letters, digits, ``_``, ``-``; no dots, no separators).

    The resolved path is checked to lie in the folder too (a symbolic link named like the file
    may point anywhere: it is refused).
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):  # fullmatch: "$" would let "x\n" through
        raise SaveNameError(str(name)[:80], "expected a plain name of letters, digits, '_' or '-' (at most 80, "
                                            "starting with a letter or digit), without a folder or an extension")
    root = os.path.realpath(folder)
    path = os.path.join(root, name + ext)
    if os.path.islink(path) or os.path.commonpath([root, os.path.realpath(path)]) != root:
        raise SaveNameError(name, f"{name + ext} would be written outside the folder {root}")
    return path


# --- texts ---------------------------------------------------------------------------------------

def _stroke_dict(s) -> dict:
    d = {"mode": s.mode, "points": [[float(x), float(y)] for x, y in s.points]}
    for k in ("width", "depth", "radius"):
        if getattr(s, k) is not None:
            d[k] = float(getattr(s, k))
    if s.mode == "smooth":
        d["strength"] = float(s.strength)
    return d


def stroke_yaml(strokes, camera: SketchCamera) -> str:
    """A stroke file (terrain.sketch.strokes) with the canvas the strokes were drawn at."""
    doc = {"canvas": [camera.width, camera.height], "strokes": [_stroke_dict(s) for s in strokes]}
    return "# drawn in farm studio over the view of the camera file beside this one\n" + \
        yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def stroke_svg(strokes, camera: SketchCamera) -> str:
    """The strokes as SVG polylines over the view (``data-mode`` and sizes as terrain.sketch.svg reads them)."""
    w, h = camera.width, camera.height
    lines = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" height="{h}">']
    for i, s in enumerate(strokes):
        attrs = [f'data-mode="{s.mode}"']
        for k in ("width", "depth", "radius"):
            if getattr(s, k) is not None:
                attrs.append(f'data-{k}="{float(getattr(s, k))!r}"')
        if s.mode == "smooth":
            attrs.append(f'data-strength="{float(s.strength)!r}"')
        pts = " ".join(f"{float(x)!r},{float(y)!r}" for x, y in s.points)
        lines.append(f'  <polyline id="stroke{i}" {" ".join(attrs)} fill="none" stroke="{_SVG_COLOUR[s.mode]}" '
                     f'stroke-width="2" points="{pts}"/>')
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def _camera_dict(camera: SketchCamera) -> dict:
    return {"position": [float(v) for v in camera.position], "heading": float(camera.heading),
            "pitch": float(camera.pitch), "bank": float(camera.bank), "fov": float(camera.fov),
            "width": int(camera.width), "height": int(camera.height)}


def camera_yaml(camera: SketchCamera) -> str:
    """A camera file for ``farm terrain sketch --camera``."""
    return yaml.safe_dump({"camera": _camera_dict(camera)}, sort_keys=False, default_flow_style=None)


def _noise_dict(session: Session) -> dict | None:
    if not session.noise_on:
        return None
    n = session.noise
    return {"noise_strength": n.noise_strength, "terrain_strength": n.terrain_strength, "seed": n.seed}


def relative_to(path: str, folder: str) -> str:
    """``path`` relative to ``folder`` when it lies inside it (a spec there names it so), else absolute."""
    root = os.path.realpath(folder)
    full = os.path.realpath(path)
    return os.path.relpath(full, root) if os.path.commonpath([root, full]) == root else full


def _files(folder: str, name: str, steps: int) -> list[dict]:
    """The file names of each step: one set for a one-view sketch, numbered sets for several."""
    tag = (lambda i: name) if steps == 1 else (lambda i: f"{name}-{i + 1}")
    return [{"strokes": safe_path(folder, tag(i) + "-strokes", ".yaml"),
             "svg": safe_path(folder, tag(i) + "-strokes", ".svg"),
             "camera": safe_path(folder, tag(i) + "-cam", ".yaml"),
             "terrain": safe_path(folder, tag(i), ".exr")} for i in range(steps)]


def _base_file(session: Session, folder: str, name: str) -> str | None:
    """The base as a file for the command line (None: a flat base, given by options)."""
    if session.base.kind == "flat":
        return None
    if session.base.kind == "file":
        return session.base.path
    return safe_path(folder, name + "-base", ".exr")


def replay_commands(session: Session, folder: str, name: str, out: str | None = None) -> list[str]:
    """The ``farm terrain sketch`` commands that rebuild the terrain from the saved strokes (run in ``folder``)."""
    steps = session.steps
    files = _files(folder, name, len(steps))
    base = _base_file(session, folder, name)
    cmds = []
    for i, st in enumerate(steps):
        last = i == len(steps) - 1
        target = (out or f"{name}.exr") if last else os.path.basename(files[i]["terrain"])
        words = ["farm", "terrain", "sketch", os.path.basename(files[i]["strokes"]), "--camera",
                 os.path.basename(files[i]["camera"]), "-o", target]
        if i > 0:
            words += ["--base", os.path.basename(files[i - 1]["terrain"])]
        elif base is not None:
            words += ["--base", relative_to(base, folder)]
        else:
            b = session.base
            words += ["--size", str(b.size), "--cell", repr(float(b.cell)), "--altitude", repr(float(b.altitude))]
            if b.rows:
                words += ["--rows", str(b.rows)]
        if last and session.noise_on:
            n = session.noise
            words += ["--noise", repr(n.noise_strength), "--terrain-strength", repr(n.terrain_strength),
                      "--noise-seed", str(n.seed)]
        cmds.append(shlex.join(words))
    return cmds


def _keys_or_view(session: Session) -> list[dict]:
    """The flight's keys; without any, the sketch camera as the one key of frame 0."""
    if session.plan.keys:
        return [key_json(k) for k in session.plan.keys]
    c = session.camera
    return [{"frame": 0, "position": [float(v) for v in c.position], "heading": c.heading, "pitch": c.pitch,
             "bank": c.bank, "fov": c.fov}]


def camera_section(session: Session) -> dict:
    """A job spec's ``camera:`` section for the flight."""
    sec = {"interpolation": session.plan.interpolation}
    if session.plan.constant_speed:
        sec["constant_speed"] = True
    sec["keyframes"] = _keys_or_view(session)
    return sec


_VIEW_FIELDS = {  # rig: {field: (default, lowest, highest, whole)}; fisheye's face_size follows its size
    "mono": {"width": (480, 16, 16384, True), "height": (270, 16, 16384, True)},
    "stereo": {"width": (480, 16, 16384, True), "height": (270, 16, 16384, True),
               "eye_separation": (30.0, 0.0, 1e6, False), "zero_parallax": (2000.0, 1e-3, 1e9, False)},
    "fisheye": {"size": (512, 16, 16384, True), "tilt": (0.0, -90.0, 90.0, False), "aperture": (180.0, 1.0, 360.0, False)},
}


def _view_numbers(rig: str, view: dict) -> dict:
    """The page's numbers for ``rig`` (only those it gave), checked."""
    from .session import _number

    out = {}
    for key, (_, lo, hi, whole) in _VIEW_FIELDS[rig].items():
        if key in view:
            v = _number(view[key], f"view.{key}", lo, hi)
            out[key] = int(round(v)) if whole else v
    return out


def view_section(view: dict | None) -> dict:
    """A job spec's ``view:`` section: mono, stereo or fisheye at the sizes asked (small defaults)."""
    view = dict(view or {})
    rig = view.pop("rig", "mono")
    if rig not in _VIEW_FIELDS:
        raise StudioInputError("view.rig", f"expected mono, stereo or fisheye, got {rig!r}")
    fields = {key: spec[0] for key, spec in _VIEW_FIELDS[rig].items()}
    fields.update(_view_numbers(rig, view))
    if rig == "fisheye":
        fields = {"size": fields["size"], "face_size": max(16, fields["size"] // 2), "tilt": fields["tilt"],
                  "aperture": fields["aperture"]}
    return {rig: fields}


def _view_for(session: Session, view: dict | None) -> dict:
    """The exported view: the opened spec's own when the page's rig is its kind (with the numbers the page
    set over it) or when the page cannot preview its kind (cube, equirect, ods: kept as it is), else the
    page's rig at the small defaults."""
    settings = session.spec_settings
    kind = settings.view_kind if settings is not None else None
    view = dict(view or {})
    if kind is None or (kind in _VIEW_FIELDS and view.get("rig", kind) != kind):
        return view_section(view)
    fields = dict(settings.sections["view"][kind] or {})
    if kind in _VIEW_FIELDS:
        fields.update(_view_numbers(kind, view))
    return {kind: fields}


def spec_yaml(session: Session, folder: str, name: str, view: dict | None = None) -> str:
    """A job spec whose terrain is the sketch (this session's strokes over its base) and camera the flight.

    Opened from a spec, the export keeps that spec's ``render``, ``view`` (unless the page chose
    another rig) and ``cluster`` sections, their file paths made to work from ``folder``.
    """
    steps = session.steps
    files = _files(folder, name, len(steps))
    last = steps[-1]
    src: dict = {"camera": _camera_dict(last.camera), "strokes": os.path.basename(files[-1]["strokes"])}
    b = session.base
    if len(steps) > 1:
        src["base"] = os.path.basename(files[-2]["terrain"])
    elif b.kind == "flat":
        src.update(altitude=float(b.altitude), size=b.size, cell=float(b.cell))
        if b.rows:
            src["rows"] = b.rows
    elif b.kind == "fbm":
        src.update(base=int(b.seed), size=b.size, cell=float(b.cell), height=float(b.height))
        if b.rows:
            src["rows"] = b.rows
    else:
        src["base"] = relative_to(_base_file(session, folder, name), folder)
    noise = _noise_dict(session)
    if noise:
        src["noise"] = noise
    cam = camera_section(session)
    frames = [k["frame"] for k in cam["keyframes"]]
    doc = {
        "name": name,
        "output": f"renders/{name}",
        "frames": f"{min(frames)}-{max(frames)}" if len(frames) > 1 else str(frames[0]),
        "terrain": {"sketch": src},
        "camera": cam,
        "view": _view_for(session, view),
        "render": {"engine": "builtin", "format": "png", "samples": 2},
    }
    if session.spec_settings is not None:
        kept = session.spec_settings.for_folder(folder)
        for key in ("render", "cluster"):
            if key in kept:
                doc[key] = kept[key]
    head = (f"# written by farm studio: the terrain is the sketch in {os.path.basename(files[-1]['strokes'])} "
            f"(drawn over {b.describe()}),\n# the camera the flight planned on the map.  farm run {name}.yaml\n")
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def tgs_text(session: Session, name: str) -> str:
    """A Terragen Classic script with one FRend per keyframe (InitAnim gives each its frame number)."""
    import tgs

    keys = session.plan.keys
    if not keys:
        raise StudioInputError("keys", "place a keyframe on the map first")
    spacing = float(session.base_hf.spacing)
    states = [tgs.key_to_state(k, spacing=spacing, base=f"{name}.") for k in keys]
    script = tgs.script_from_states(states, header=[f" written by farm studio: {len(keys)} keyframes; "
                                                    f"positions in terrain units of {spacing:g} m"])
    return script.to_text()


# --- saving --------------------------------------------------------------------------------------

def save(session: Session, folder: str, what: str, name: str, *, fmt: str = ".ter", view: dict | None = None,
         image=None) -> list[str]:
    """Write ``what`` (one of SAVE_KINDS) as ``name`` in ``folder``; the paths written.

    ``strokes`` writes each step's YAML, SVG and camera file (and, for a sketch of several
    steps, the terrain each step leaves, which the next one draws over); ``spec`` writes the
    strokes too, and the base terrain when the base is neither flat, generated nor a file.
    """
    with session.lock:
        if what == "strokes":
            return _save_strokes(session, folder, name)
        if what == "terrain":
            return [_save_terrain(session, folder, name, fmt)]
        if what == "image":
            from .png import encode_png
            from .views import render_view

            pixels = image if image is not None else render_view(session.heightfield(), session.camera)
            path = safe_path(folder, name, ".png")
            atomic_write_bytes(path, encode_png(pixels, level=6))
            return [path]
        if what == "spec":
            path = safe_path(folder, name, ".yaml")
            _check_not_input(session, [path])
            written = _save_strokes(session, folder, name)
            text = spec_yaml(session, folder, name, view)
            atomic_write_text(path, text)
            return written + [path]
        if what == "tgs":
            path = safe_path(folder, name, ".tgs")
            atomic_write_text(path, tgs_text(session, name), newline="\r\n")  # Terragen is a Windows tool
            return [path]
    raise StudioInputError("what", f"expected one of {', '.join(SAVE_KINDS)}, got {what!r}")


def _save_strokes(session: Session, folder: str, name: str) -> list[str]:
    from terrain.formats import write_heightfield

    files = _files(folder, name, len(session.steps))
    _check_not_input(session, [p for f in files for p in f.values()])
    written = []
    for i, (st, f) in enumerate(zip(session.steps, files)):
        strokes = [e.stroke for e in st.sketch.edits]
        atomic_write_text(f["strokes"], stroke_yaml(strokes, st.camera))
        atomic_write_text(f["svg"], stroke_svg(strokes, st.camera))
        atomic_write_text(f["camera"], camera_yaml(st.camera))
        written += [f["strokes"], f["svg"], f["camera"]]
        if i < len(session.steps) - 1:  # the next step draws over this terrain, exactly (float32 EXR)
            write_heightfield(f["terrain"], st.sketch.heightfield())
            written.append(f["terrain"])
    if session.base.kind == "fbm" or session.base.kind == "built":
        base = safe_path(folder, name + "-base", ".exr")
        _check_not_input(session, [base])
        write_heightfield(base, session.base_hf)
        written.append(base)
    return written


def _check_not_input(session: Session, outputs: list[str]) -> None:
    """Refuse to write over what the session was opened from (its base terrain, spec, stroke file)."""
    from projections.files import overlapping_paths

    inputs = [p for p in (*session.inputs, session.base.path if session.base.kind == "file" else None) if p]
    clash = overlapping_paths(outputs, inputs)
    if clash:
        raise StudioInputError("name", f"saving would overwrite {clash[0][1]}, which this session was opened "
                                       "from; choose another name")


def _save_terrain(session: Session, folder: str, name: str, fmt: str) -> str:
    from terrain.formats import FORMATS, write_heightfield

    ext = fmt if fmt.startswith(".") else "." + fmt
    writable = [e for e in FORMATS if FORMATS[e].writes]  # .hgt tiles are read, never written
    if ext not in writable:
        raise StudioInputError("format", f"expected one of {', '.join(writable)}, got {fmt!r}")
    path = safe_path(folder, name, ext)
    _check_not_input(session, [path])
    write_heightfield(path, session.heightfield())
    return path


# --- importing -----------------------------------------------------------------------------------

def import_tgs(text: str, name: str, spacing: float) -> tuple:
    """Keyframes (``tgs.CameraKey``, metres) of a .tgs script: one per FRend, each at its InitAnim frame."""
    import warnings

    import tgs

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            script = tgs.parse_script(text, name)
            states = tgs.run_script(script)
            keys = tgs.keys_from_states(states, spacing=spacing, file=name)
    except tgs.TgsError as exc:
        raise StudioInputError(name, str(exc)) from None
    if not keys:
        raise StudioInputError(name, "the script has no keyframes (no FRend)")
    frames = [s.frame for s in states]
    if len(set(frames)) != len(frames):
        raise StudioInputError(name, "two FRends render the same frame number")
    return tuple(sorted((replace(k, frame=int(f)) for k, f in zip(keys, frames)), key=lambda k: k.frame))


def import_spec(text: str, name: str, folder: str, spacing: float) -> tuple[tuple, str, bool]:
    """(keys, interpolation, constant_speed) of a job spec's camera section (the rest of the spec is not read)."""
    import tgs
    from jobs.errors import SpecValidationError
    from jobs.schema import Builder, _Invalid
    from jobs.spec import CameraSection
    from jobs.yamlsource import load_located

    path = os.path.join(os.path.realpath(folder), os.path.basename(name) or "spec.yaml")  # relative paths: the folder's
    shown = os.path.basename(name) or "the imported spec"  # an upload: no file on disk to name
    try:
        located = load_located(text, shown)
    except SpecValidationError as exc:
        raise StudioInputError(name, str(exc)) from None
    doc = located.data
    if not isinstance(doc, dict) or not isinstance(doc.get("camera"), dict):
        raise StudioInputError(name, "expected a job spec with a camera section")
    b = Builder(located, os.path.dirname(path))
    try:
        cam = b.build(CameraSection, doc["camera"], "camera")
    except _Invalid:
        cam = None
    if b.problems or cam is None:
        raise StudioInputError(name, "; ".join(str(p) for p in b.problems) or "the camera section is not valid")
    if getattr(cam, "geo_keyframes", lambda: ())():
        raise StudioInputError(name, "geo keyframes ([longitude, latitude, altitude]) need the spec's terrain: "
                                     "open the spec itself with farm studio SPEC")
    if cam.tgs:
        try:
            keys = tgs.load_camera_path(cam.tgs, spacing=spacing, tweens=cam.tweens)
        except tgs.TgsError as exc:
            raise StudioInputError(name, str(exc)) from None
    else:
        keys = [tgs.CameraKey(frame=k.frame, position=tuple(float(v) for v in k.position), heading=k.heading,
                              pitch=k.pitch, bank=k.bank, fov=fov) for k, fov in zip(cam.keyframes, cam.fovs())]
    return tuple(sorted(keys, key=lambda k: k.frame)), cam.interpolation, cam.constant_speed
