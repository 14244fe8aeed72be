"""Drive an external Terragen: write the task's .tgs, run the program, convert its image.

The command is an argument list (never a shell) with placeholders filled per
task: ``{tgs}`` the script written for the task, ``{world}`` the world or
project file, ``{terrain}`` the terrain as a .ter (converted when the job's
terrain is another format), ``{frame}`` the frame number, ``{output}`` the
image the program should write (Terragen 4's ``-o``). Templates:

- ``classic``: ``Terragen.exe -hide -exit -w {world} -t {terrain} -s {tgs} {frame}``
  (Terragen 0.9's documented command line; it renders the script's FRend for
  that frame and names the image after ``InitAnim``: base + 4-digit frame).
- ``tg4``: ``tgdcli -p {world} -hide -exit -r -f {frame} -o {output}`` (a
  Terragen 4 project renders its own animated camera; the .tgs is still
  written next to it as the record of the camera the job asked for).

The program runs in its own session so that a timeout kills its whole
process tree; stdout and stderr go to the task's log.

Example
-------
>>> TerragenRenderer(template="classic").argv({"tgs": "a.tgs", "world": "w.tgw", "terrain": "t.ter",
...                                            "frame": "7", "output": "o.bmp"})[-3:]
['-s', 'a.tgs', '7']
"""
from __future__ import annotations

import glob
import os
import shlex
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from projections.camera import Camera

from .errors import RenderError, RendererNotFound, RenderTimeout
from .request import RenderRequest

__all__ = ["TerragenRenderer", "TEMPLATES", "write_task_script", "widen_for_terragen"]

TEMPLATES: dict[str, tuple[str, ...]] = {
    "classic": ("Terragen.exe", "-hide", "-exit", "-w", "{world}", "-t", "{terrain}", "-s", "{tgs}", "{frame}"),
    "tg4": ("tgdcli", "-p", "{world}", "-hide", "-exit", "-r", "-f", "{frame}", "-o", "{output}"),
}
PLACEHOLDERS = ("tgs", "world", "terrain", "frame", "output")
IMAGE_EXTS = (".bmp", ".tga", ".tif", ".tiff", ".png", ".exr")


@dataclass(frozen=True)
class TerragenRenderer:
    """Settings of the Terragen adapter (the job spec's ``render:`` options with ``engine: terragen``).

    Example
    -------
    >>> TerragenRenderer(template="tg4", world="missing.tgd").validate()
    [('world', 'no such file: missing.tgd')]
    """

    #: The passes a job may ask of Terragen: its picture, and the frame's own matte (no depth, normal or coverage).
    PASSES: ClassVar[frozenset[str]] = frozenset({"rgb", "alpha"})

    template: Literal["classic", "tg4"] = field(default="classic", metadata={"doc": "command-line template: 'classic' (Terragen 0.9 Terragen.exe) or 'tg4' (Terragen 4 tgdcli)"})
    program: str | None = field(default=None, metadata={"doc": "the executable, replacing the template's first word (e.g. a full path to Terragen.exe)"})
    command: tuple[str, ...] | None = field(default=None, metadata={"doc": "the whole argument list instead of a template; placeholders {tgs} {world} {terrain} {frame} {output}"})
    world: str | None = field(default=None, metadata={"doc": "world file (.tgw, Classic) or project (.tgd, Terragen 4): image size, sky, surfaces", "path": True})
    timeout: float | None = field(default=None, metadata={"doc": "seconds a frame may take before the renderer's process tree is killed (the task's own timeout wins)"})
    path_style: Literal["native", "wine"] = field(default="native", metadata={"doc": "'wine' passes paths as Z:\\... for a Windows Terragen run through wine"})
    keep_files: bool = field(default=False, metadata={"doc": "keep the task's working folder (script, terrain, raw image) after success"})

    def validate(self) -> list[tuple[str, str]]:
        problems = []
        argv = self.command if self.command is not None else TEMPLATES[self.template]
        if not argv:
            problems.append(("command", "expected a non-empty argument list"))
        for arg in argv or ():
            try:
                arg.format(**{k: "" for k in PLACEHOLDERS})
            except (KeyError, IndexError, ValueError) as exc:
                problems.append(("command", f"bad placeholder in {arg!r} ({exc}); known: {', '.join('{' + p + '}' for p in PLACEHOLDERS)}"))
        if any("{world}" in a for a in argv or ()) and self.world is None:
            problems.append(("world", "the command uses {world} but no world file is given"))
        if self.world is not None and not os.path.exists(self.world):
            problems.append(("world", f"no such file: {self.world}"))
        if self.timeout is not None and self.timeout <= 0:
            problems.append(("timeout", f"expected a positive number of seconds, got {self.timeout}"))
        return problems

    def argv(self, values: dict[str, str]) -> list[str]:
        """The command with its placeholders filled in."""
        template = list(self.command if self.command is not None else TEMPLATES[self.template])
        if self.program is not None:
            template[0] = self.program
        try:
            return [a.format(**values) for a in template]
        except (KeyError, IndexError, ValueError) as exc:
            raise RenderError(f"bad placeholder in the Terragen command ({exc})") from None

    def render(self, request: RenderRequest) -> None:
        """Write the script, run Terragen for the frame, convert its image to ``request.output``."""
        _render(self, request)

    def __call__(self, request: RenderRequest) -> None:
        self.render(request)


def widen_for_terragen(camera: Camera) -> tuple[Camera, int, int]:
    """A symmetric-frustum camera that covers an off-axis one, and the columns to drop (left, right).

    Terragen has no lens shift, so an off-axis stereo eye is rendered wider and
    cropped (docs/conventions.md): shift s = D/W drops D columns on the left,
    s = −D/W on the right.
    """
    sx, sy = camera.shift
    if sy != 0.0:
        raise RenderError(f"Terragen cannot render a vertical lens shift ({sy}); only horizontal stereo shifts are supported")
    if sx == 0.0:
        return camera, 0, 0
    d_f = abs(sx) * camera.width
    d = int(round(d_f))
    if abs(d - d_f) > 1e-6:
        raise RenderError(f"the lens shift {sx} is not a whole number of columns ({d_f:.4f}) for width {camera.width}")
    import math

    t = math.tan(math.radians(camera.fov) / 2.0)
    fov = math.degrees(2.0 * math.atan(t * (camera.width + d) / camera.width))
    wide = camera.replace(width=camera.width + d, fov=fov, shift=(0.0, 0.0))
    return wide, (d if sx > 0 else 0), (d if sx < 0 else 0)


def write_task_script(path: str, camera: Camera, frame: int, image_base: str, spacing: float,
                      origin: tuple[float, float] = (0.0, 0.0), sun: tuple[float, float] | None = None,
                      terrain_path: str | None = None) -> None:
    """Write a one-frame .tgs: InitAnim image_base, frame; the camera in terrain units; FRend.

    Positions become terrain units (metres / spacing, from the grid's origin);
    the field of view becomes Terragen's zoom.
    """
    from tgs import FrameState, script_from_states
    from tgs.script import Comment, Script

    x, y, z = camera.position
    state = FrameState(
        frame=int(frame), base=image_base,
        position=((x - origin[0]) / spacing, (y - origin[1]) / spacing, z / spacing),
        heading=float(camera.heading), pitch=float(camera.pitch), bank=float(camera.bank),
        zoom=float(camera.zoom), sun=tuple(float(v) for v in sun) if sun is not None else None,
    )
    script = script_from_states([state], header=[f" tgs-farm task: frame {frame}, {camera.width}x{camera.height}, "
                                                 f"{spacing:g} m per terrain unit"])
    script.write(path)


def _native(path: str, style: str) -> str:
    if style == "wine":
        return "Z:" + os.path.abspath(path).replace("/", "\\")
    return path


def _terrain_for(request: RenderRequest, work: str):
    """(path of a .ter for the program, Heightfield spacing and origin)."""
    from .builtin.scene import load_terrain

    hf = load_terrain(request.terrain)
    if request.terrain.lower().endswith(".ter"):
        return request.terrain, hf
    try:
        from terrain import write_heightfield
    except ImportError as exc:
        raise RenderError("cannot convert the terrain to .ter (terrain.write_heightfield missing)", path=request.terrain) from exc
    ter = os.path.join(work, "terrain.ter")
    try:
        write_heightfield(ter, hf)
    except Exception as exc:
        raise RenderError(f"cannot convert the terrain to .ter: {exc}", path=request.terrain) from exc
    return ter, hf


def _kill_tree(proc: subprocess.Popen) -> None:
    """Terminate the renderer's whole session: SIGTERM, a moment's grace, then SIGKILL."""
    for sig, grace in ((signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace)
            # the leader is gone; make sure nothing it spawned is left in the group
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            return
        except subprocess.TimeoutExpired:
            continue
        return


def _run(argv: list[str], cwd: str, log: str, timeout: float | None) -> int:
    with open(log, "ab") as lf:
        lf.write(f"$ {shlex.join(argv)}\n".encode())
        lf.flush()
        start = time.monotonic()
        try:
            proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=lf, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        except FileNotFoundError as exc:
            lf.write(f"cannot start: {exc}\n".encode())
            raise RendererNotFound(f"cannot start the renderer ({exc.strerror})", path=argv[0], log=log) from None
        except PermissionError as exc:
            raise RendererNotFound(f"cannot start the renderer ({exc.strerror})", path=argv[0], log=log) from None
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_tree(proc)
            lf.write(f"\n[tgs-farm] killed after {timeout:g} s\n".encode())
            raise RenderTimeout(f"the renderer ran past its {timeout:g} s limit and was killed", path=argv[0], log=log) from None
        except BaseException:
            _kill_tree(proc)
            raise
        lf.write(f"\n[tgs-farm] exit status {rc} after {time.monotonic() - start:.1f} s\n".encode())
        return rc


def _find_image(base: str, frame: int, explicit: str | None) -> str | None:
    if explicit and os.path.exists(explicit):
        return explicit
    for pattern in (f"{base}{frame:04d}", f"{base}{frame:03d}", f"{base}{frame}"):
        for ext in IMAGE_EXTS:
            for cand in (pattern + ext, pattern + ext.upper()):
                if os.path.exists(cand):
                    return cand
    hits = sorted(p for p in glob.glob(glob.escape(base) + "*") if os.path.splitext(p)[1].lower() in IMAGE_EXTS)
    return hits[0] if len(hits) == 1 else None


def _convert(src: str, request: RenderRequest, crop: tuple[int, int], expect: tuple[int, int], log: str | None) -> None:
    from projections.imageio import read_image, srgb_to_linear, write_image

    try:
        img = read_image(src)
    except Exception as exc:
        raise RenderError(f"the renderer's image cannot be read: {exc}", path=src, log=log) from None
    px = img.pixels
    h, w = px.shape[:2]
    if (w, h) != expect:
        raise RenderError(f"the renderer wrote {w}x{h} but the view needs {expect[0]}x{expect[1]} "
                          "(set the image size in the world file)", path=src, log=log)
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    px = px[..., :3]
    left, right = crop
    px = px[:, left: w - right]
    ext = os.path.splitext(request.output)[1].lower()
    meta = {"software": "Terragen via tgs-farm", "frame": int(request.frame), "view": str(request.view)}
    if ext == ".exr":
        # BMP/TGA/TIFF from Terragen hold sRGB-encoded display colour; EXR holds linear light
        data = px if src.lower().endswith(".exr") else srgb_to_linear(np.clip(px, 0.0, 1.0))
        write_image(request.output, data.astype(np.float32), ("R", "G", "B"), meta)
    else:
        write_image(request.output, px, ("R", "G", "B"), meta)


def _render(settings: TerragenRenderer, request: RenderRequest) -> None:
    out_dir = os.path.dirname(os.path.abspath(request.output))
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(request.output))[0]
    work = tempfile.mkdtemp(prefix=f".tg-{stem}-", dir=out_dir)
    log = request.log
    if log:
        os.makedirs(os.path.dirname(os.path.abspath(log)) or ".", exist_ok=True)
    else:
        log = os.path.join(work, "terragen.log")
    ok = False
    try:
        camera, left, right = widen_for_terragen(request.camera)
        ter, hf = _terrain_for(request, work)
        style = settings.path_style
        base = os.path.join(work, "frame")
        tgs_path = os.path.join(work, "task.tgs")
        write_task_script(tgs_path, camera, request.frame, _native(base, style), hf.spacing,
                          tuple(hf.origin), request.sun)
        explicit = os.path.join(work, f"frame{request.frame:04d}.tif")
        values = {"tgs": _native(tgs_path, style), "world": _native(os.path.abspath(settings.world), style) if settings.world else "",
                  "terrain": _native(os.path.abspath(ter), style), "frame": str(int(request.frame)),
                  "output": _native(explicit, style)}
        argv = settings.argv(values)
        timeout = request.timeout if request.timeout is not None else settings.timeout
        rc = _run(argv, work, log, timeout)
        found = _find_image(base, request.frame, explicit)
        if rc != 0:
            raise RenderError("the renderer failed", path=argv[0], returncode=rc, log=log, retryable=rc < 0)
        if found is None:
            raise RenderError(f"the renderer exited normally but wrote no image for frame {request.frame} "
                              f"(looked for {os.path.basename(base)}{request.frame:04d}.bmp/.tga/.tif in {work})",
                              path=argv[0], returncode=rc, log=log)
        _convert(found, request, (left, right), (camera.width, camera.height), log)
        ok = True
    finally:
        if (ok and not settings.keep_files) or (not ok and log != os.path.join(work, "terragen.log")):
            shutil.rmtree(work, ignore_errors=True)
