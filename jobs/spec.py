"""The job spec: frozen dataclasses, loaded from YAML with every problem reported at once.

Sections that belong to other rooms are looked up in their registries:
``terrain.SOURCES`` and ``terrain.ERODERS``, ``projections.RIGS``, and the
renderer registry that ``farm`` passes in (jobs does not import farm).
"""
from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

from projections.image_formats import OUTPUT_FORMATS, PASSES, pass_problems

from . import deliver
from .errors import FrameCountError, FrameRangeError, Problem, SpecValidationError
from .frames import MAX_FRAMES, format_frames, parse_frames
from .schema import Builder, _Invalid, _show, suggest, unknown_name
from .yamlsource import Located, decode_spec_bytes, load_located

__all__ = [
    "Spec", "Keyframe", "CameraSection", "TerrainSection", "ViewSection", "RenderSection",
    "LocalClusterSection", "JobqueueSection", "ClusterSection", "ExecutionSection", "load_spec", "parse_spec",
    "TOP_LEVEL_KEYS", "IMAGE_EXTENSIONS", "MAX_FRAMES", "MAX_SPEC_BYTES", "MAX_TWEENS", "MAX_RENDER_TASKS",
]

#: Largest spec file read (real specs are a few kilobytes).
MAX_SPEC_BYTES = 1 << 20
#: Most frames between two script keyframes (the whole path must stay within MAX_FRAMES).
MAX_TWEENS = 100_000
#: Most render tasks (frames × views per frame) one job may plan.
MAX_RENDER_TASKS = 1_000_000
#: Most local worker processes, threads per worker, and retries of a task.
MAX_WORKERS, MAX_THREADS, MAX_RETRIES = 1024, 256, 100

#: The image formats ``render.format`` names: the one table, ``projections.image_formats.OUTPUT_FORMATS``
#: (name → OutputFormat; its ``extension`` names the files).
IMAGE_EXTENSIONS = OUTPUT_FORMATS
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Keyframe:
    """One camera keyframe, in docs/conventions.md's frame (metres; degrees)."""

    frame: int = field(metadata={"doc": "frame number of this keyframe"})
    position: tuple[float, float, float] = field(metadata={"doc": "camera position [x, y, z] in metres (z is the absolute altitude); "
                                                                  "with geo: [longitude, latitude, altitude in metres]"})
    heading: float = field(default=0.0, metadata={"doc": "degrees clockwise from north (+y), 90 looks east"})
    pitch: float = field(default=0.0, metadata={"doc": "degrees, positive looks up, -90 straight down"})
    bank: float = field(default=0.0, metadata={"doc": "degrees, positive rolls the right side down"})
    fov: float | None = field(default=None, metadata={"doc": "horizontal field of view in degrees (or give zoom)"})
    zoom: float | None = field(default=None, metadata={"doc": "Terragen zoom; fov = 2·atan(1/zoom)"})
    geo: bool | None = field(default=None, metadata={"doc": "position is [longitude, latitude, altitude] on the geo-referenced "
                                                            "terrain (terrain: {dem: ...}); default: camera.geo"})

    def validate(self) -> list[tuple[str, str]]:
        problems = []
        if self.fov is not None and self.zoom is not None:
            problems.append(("zoom", "give fov or zoom, not both"))
        if self.fov is not None and not 0 < self.fov < 180:
            problems.append(("fov", f"expected a field of view between 0 and 180 degrees, got {self.fov}"))
        if self.zoom is not None and self.zoom <= 0:
            problems.append(("zoom", f"expected a positive zoom, got {self.zoom}"))
        if not -90.0 <= self.pitch <= 90.0:
            problems.append(("pitch", f"expected a pitch between -90 and 90 degrees, got {self.pitch}"))
        return problems


@dataclass(frozen=True)
class CameraSection:
    """The camera path: keyframes inline or from a Terragen script, and how to interpolate them."""

    keyframes: tuple[Keyframe, ...] = field(default=(), metadata={"doc": "inline keyframes (at least one)"})
    tgs: str | None = field(default=None, metadata={"path": True, "doc": "a Terragen Classic .tgs script whose FRend frames are the keyframes"})
    tweens: int = field(default=0, metadata={"doc": f"with tgs: frames between consecutive script keyframes (0 to {MAX_TWEENS}; "
                                                    f"the whole path at most {MAX_FRAMES} frames)"})
    interpolation: Literal["spline", "linear"] = field(default="spline", metadata={"doc": "spline (C1 Catmull-Rom) or linear"})
    constant_speed: bool = field(default=False, metadata={"doc": "reparameterise the path to constant speed"})
    fov: float = field(default=60.0, metadata={"doc": "horizontal field of view for keyframes that give neither fov nor zoom"})
    hold: bool = field(default=False, metadata={"doc": "allow frames before the first or after the last keyframe (the camera "
                                                       "holds still there); without it such frames are a problem, unless "
                                                       "the terrain changes per frame"})
    geo: bool = field(default=False, metadata={"doc": "keyframe positions are [longitude, latitude, altitude in metres], "
                                                      "converted with the terrain's georef (terrain: {dem: ...}); a "
                                                      "keyframe's own geo overrides it"})

    def geo_keyframes(self) -> tuple[int, ...]:
        """Indices of the inline keyframes whose positions are [lon, lat, alt]."""
        return tuple(i for i, k in enumerate(self.keyframes) if (self.geo if k.geo is None else k.geo))

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if self.tgs and self.geo:
            out.append(("geo", "geo keyframes are inline keyframes; a tgs script's positions are in terrain units"))
        for i in self.geo_keyframes():
            lon, lat, _ = self.keyframes[i].position
            if not (-180.0 <= lon <= 360.0 and -90.0 <= lat <= 90.0):
                out.append((f"keyframes[{i}].position", f"expected [longitude, latitude, altitude] with a longitude "
                                                        f"of -180..360 and a latitude of -90..90 degrees, got "
                                                        f"[{lon:g}, {lat:g}, ...]"))
        if self.tgs and self.keyframes:
            out.append(("tgs", "give keyframes or tgs, not both"))
        elif not self.tgs and not self.keyframes:
            out.append(("keyframes", "expected at least one keyframe (or tgs: a script)"))
        frames = [k.frame for k in self.keyframes]
        if len(set(frames)) != len(frames):
            out.append(("keyframes", f"two keyframes share a frame number ({sorted(frames)})"))
        if not 0 <= self.tweens <= MAX_TWEENS:
            out.append(("tweens", f"expected 0 to {MAX_TWEENS} tweens, got {self.tweens}"))
        if not 0 < self.fov < 180:
            out.append(("fov", f"expected a field of view between 0 and 180 degrees, got {self.fov}"))
        return out

    def fovs(self) -> tuple[float, ...]:
        """The horizontal field of view of each inline keyframe (fov, else from zoom, else ``fov``)."""
        from projections import zoom_to_fov

        return tuple(k.fov if k.fov is not None else zoom_to_fov(k.zoom) if k.zoom else self.fov for k in self.keyframes)

    def span(self) -> tuple[int, int] | None:
        """First and last keyframe of inline keyframes (None for a script, whose frames come from the file)."""
        if not self.keyframes:
            return None
        frames = [k.frame for k in self.keyframes]
        return min(frames), max(frames)


@dataclass(frozen=True)
class TerrainSection:
    """Where the heightfield comes from (one of ``terrain.SOURCES``), then optional erosion."""

    kind: str
    source: Any
    erode: tuple[tuple[str, Any], ...] = ()

    @property
    def per_frame(self) -> bool:
        return bool(getattr(self.source, "per_frame", False))


@dataclass(frozen=True)
class ViewSection:
    """What each frame is rendered as: one of ``projections.RIGS`` (mono, stereo, cube, fisheye, equirect)."""

    kind: str
    rig: Any


@dataclass(frozen=True)
class RenderSection:
    """The renderer (``engine``), the image format, the passes each frame carries, and the engine's own settings.

    ``passes`` are names from ``projections.image_formats.PASSES`` (rgb, alpha, depth,
    coverage, normal; default rgb and alpha); ``validate`` refuses what the
    format cannot hold (``projections.image_formats.pass_problems``) and what the
    renderer cannot produce (its class's ``PASSES``), before anything renders.
    """

    engine: str
    format: str
    renderer: Any
    passes: tuple[str, ...] = ("rgb", "alpha")

    @property
    def extension(self) -> str:
        return OUTPUT_FORMATS[self.format].extension.lstrip(".")

    def validate(self) -> list[tuple[str, str]]:
        out = [("passes", p) for p in pass_problems(self.format, self.passes)]
        produces = getattr(type(self.renderer), "PASSES", None)  # None: the renderer does not say
        cannot = [p for p in PASSES if p in self.passes and produces is not None and p not in produces]
        if cannot:
            out.append(("passes", f"the {self.engine} renderer cannot produce the {', '.join(cannot)} "
                                  f"pass{'es' if len(cannot) > 1 else ''} (it produces "
                                  f"{', '.join(p for p in PASSES if p in produces)})"))
        if getattr(self.renderer, "alpha", False) is True:
            out.append(("alpha", "a job chooses its channels with render.passes: [rgb, coverage] gives the "
                                 "terrain matte (0 for sky) as alpha"))
        return out


@dataclass(frozen=True)
class LocalClusterSection:
    """A dask LocalCluster on this machine."""

    workers: int | None = field(default=None, metadata={"doc": f"worker processes (default: one per core; at most {MAX_WORKERS})"})
    threads: int = field(default=1, metadata={"doc": f"threads per worker (at most {MAX_THREADS})"})
    memory_limit: str | None = field(default=None, metadata={"doc": "per-worker memory limit, e.g. '4GiB' (default: dask's)"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if self.workers is not None and not 1 <= self.workers <= MAX_WORKERS:
            out.append(("workers", f"expected 1 to {MAX_WORKERS} workers, got {self.workers}"))
        if not 1 <= self.threads <= MAX_THREADS:
            out.append(("threads", f"expected 1 to {MAX_THREADS} threads, got {self.threads}"))
        return out


@dataclass(frozen=True)
class JobqueueSection:
    """An HPC cluster through dask-jobqueue (pip install 'tgs-farm[jobqueue]')."""

    system: Literal["slurm", "pbs", "sge"] = field(metadata={"doc": "the batch system"})
    jobs: int = field(default=1, metadata={"doc": "batch jobs to start (each runs one dask worker)"})
    cores: int = field(default=1, metadata={"doc": "cores per job"})
    memory: str = field(default="4GiB", metadata={"doc": "memory per job"})
    queue: str | None = field(default=None, metadata={"doc": "queue or partition"})
    walltime: str | None = field(default=None, metadata={"doc": "walltime per job, e.g. '02:00:00'"})
    account: str | None = field(default=None, metadata={"doc": "account or project to charge"})
    options: dict = field(default_factory=dict, metadata={"doc": "further keyword arguments for the dask-jobqueue cluster class"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if not 1 <= self.jobs <= MAX_WORKERS:
            out.append(("jobs", f"expected 1 to {MAX_WORKERS} batch jobs, got {self.jobs}"))
        if not 1 <= self.cores <= MAX_THREADS:
            out.append(("cores", f"expected 1 to {MAX_THREADS} cores per job, got {self.cores}"))
        return out


@dataclass(frozen=True)
class ClusterSection:
    """Where tasks run: a local cluster (default), an existing scheduler, or an HPC batch system."""

    local: LocalClusterSection | None = field(default=None, metadata={"doc": "a LocalCluster (the default)"})
    address: str | None = field(default=None, metadata={"doc": "an existing dask scheduler, tcp://host:8786 or tls://host:8786"})
    jobqueue: JobqueueSection | None = field(default=None, metadata={"doc": "an HPC cluster through dask-jobqueue"})
    tls_ca: str | None = field(default=None, metadata={"path": True, "doc": "CA certificate for tls:// addresses"})
    tls_cert: str | None = field(default=None, metadata={"path": True, "doc": "client certificate for tls://"})
    tls_key: str | None = field(default=None, metadata={"path": True, "doc": "client key for tls://"})

    def validate(self) -> list[tuple[str, str]]:
        given = [k for k in ("local", "address", "jobqueue") if getattr(self, k) is not None]
        if len(given) > 1:
            return [(given[1], f"give one of local, address, jobqueue, not {' and '.join(given)}")]
        if self.address is not None and not re.match(r"^(tcp|tls|inproc|ucx)://", self.address):
            return [("address", f"expected a scheduler address such as tcp://host:8786, got {self.address!r}")]
        return []


@dataclass(frozen=True)
class ExecutionSection:
    """How the farm treats tasks: retries, timeouts, order."""

    retries: int = field(default=2, metadata={"doc": f"times a failed task is tried again (at most {MAX_RETRIES})"})
    timeout: float | None = field(default=None, metadata={"doc": "seconds a task may run before it is stopped and counts as failed"})
    preview_every: int = field(default=0, metadata={"doc": "render every Nth frame first (0: in order)"})
    priority: int = field(default=0, metadata={"doc": "priority of this job's tasks on a shared scheduler (higher first)"})
    allow_constant: bool = field(default=False, metadata={"doc": "accept outputs whose pixels are all one value"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if not 0 <= self.retries <= MAX_RETRIES:
            out.append(("retries", f"expected 0 to {MAX_RETRIES}, got {self.retries}"))
        if self.timeout is not None and self.timeout <= 0:
            out.append(("timeout", "expected a positive number of seconds"))
        if self.preview_every < 0:
            out.append(("preview_every", "expected 0 or more"))
        return out


@dataclass(frozen=True)
class Spec:
    """A whole job: what to render, from what, with what, where."""

    name: str
    output: str
    frames: tuple[int, ...]
    terrain: TerrainSection
    camera: CameraSection
    view: ViewSection
    render: RenderSection
    cluster: ClusterSection = ClusterSection()
    execution: ExecutionSection = ExecutionSection()
    file: str = ""
    #: ``deliver:``: (kind, deliverable) pairs, kinds of ``delivery.DELIVERABLES`` (jobs/deliver.py).
    deliver: tuple[tuple[str, Any], ...] = ()
    #: ``qc:``: a ``delivery.qc.QcSettings`` (None: its defaults).
    qc: Any = None


TOP_LEVEL_KEYS = {
    "name": "job name; names the output files (letters, digits, '_', '-', '.')",
    "output": "output directory, relative to the spec file",
    "frames": f"frame range: '0-47', '0-100x4', '1,5,9-12' (at most {MAX_FRAMES} frames, and {MAX_RENDER_TASKS} "
              "render tasks counting each view, per job); with camera.tgs, default: the script's frames",
    "terrain": "the terrain source: one of terrain.SOURCES, then optional erode",
    "camera": "the camera path",
    "view": "what each frame is rendered as: one of projections.RIGS",
    "render": "renderer engine, image format and engine settings",
    "cluster": "where the tasks run",
    "execution": "retries, timeouts and order",
    "deliver": "movies and image sequences made from the finished frames: a list of delivery.DELIVERABLES "
               "(docs/delivery.md)",
    "qc": "the picture checks run on a deliverable's frames before it is made",
}


def terrain_spacing(source) -> float:
    """Metres per terrain unit for a .tgs path: the source's grid spacing (a .ter's SCAL), else 30."""
    hint = getattr(source, "spacing_hint", None)
    value = hint() if callable(hint) else None
    return float(value or getattr(source, "cell", None) or 30.0)


def _tgs_errors() -> tuple[type[BaseException], ...]:
    import tgs
    from terrain.errors import TerrainError

    # A script that the tgs reader chokes on is still the user's input: a problem, not a traceback.
    return (tgs.TgsError, TerrainError, OSError, ValueError, ArithmeticError)


def _check_tgs(b: Builder, cam: CameraSection, parts: dict) -> None:
    """Read the script now so its errors are spec problems; without ``frames``, take the script's.

    Sets ``parts["camera_span"]``: the first and last frame of the script's path.
    """
    import tgs

    terrain_section = parts.get("terrain")
    try:
        spacing = terrain_spacing(terrain_section.source) if terrain_section else 30.0
        with warnings.catch_warnings():
            if cam.tweens:  # the script's warnings come once, from the tweened read below
                warnings.simplefilter("ignore")
            keys = tgs.load_camera_path(cam.tgs, spacing=spacing, tweens=0)
        count = (len(keys) - 1) * (cam.tweens + 1) + 1  # known before the tweens are made
        if count > MAX_FRAMES:
            b.fail("camera.tweens", f"{len(keys)} script keyframes with {cam.tweens} tweens make a {count}-frame path, "
                                    f"more than the limit of {MAX_FRAMES} frames")
            return
        if cam.tweens:
            keys = tgs.load_camera_path(cam.tgs, spacing=spacing, tweens=cam.tweens)
    except _tgs_errors() as exc:
        b.fail("camera.tgs", str(exc))
        return
    if not keys:
        b.fail("camera.tgs", f"{cam.tgs}: the script has no keyframes (no FRend)")
        return
    first, last = min(k.frame for k in keys), max(k.frame for k in keys)
    parts["camera_span"] = (first, last)
    parts["camera_fovs"] = tuple(float(k.fov) for k in keys)
    if "frames" not in parts and "frames" not in b.source.data:
        parts["frames"] = tuple(range(first, last + 1))


def _check_span(b: Builder, cam: CameraSection, frames: tuple[int, ...], span: tuple[int, int],
                terrain_section: TerrainSection | None) -> None:
    """Frames outside the camera path would render the same picture again: a problem unless held."""
    if cam.hold or (terrain_section is not None and terrain_section.per_frame):
        return
    first, last = span
    outside = [f for f in frames if not first <= f <= last]
    if not outside:
        return
    where = f"frame {first}" if first == last else f"frames {first}-{last}"
    shown = format_frames(outside)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    b.fail("frames", f"{len(outside)} of the frames ({shown}) lie outside the camera path, which covers {where}; "
                     "they would render the same picture as its first or last frame (set camera: {hold: true} "
                     "to allow that, or shorten frames)")


def _check_geo(b: Builder, cam: CameraSection, terrain_section: TerrainSection) -> None:
    """Keyframes in lon/lat need a terrain that knows where it lies on the Earth (a ``georef()``)."""
    if callable(getattr(terrain_section.source, "georef", None)):
        _check_geo_near(b, cam, terrain_section.source)
        return  # its own validate has read the files' headers (a bad DEM is a problem at terrain.dem)
    first = cam.geo_keyframes()[0]
    where = "camera.geo" if cam.geo and cam.keyframes[first].geo is None else f"camera.keyframes[{first}].geo"
    b.fail(where, f"geo keyframes give [longitude, latitude, altitude], which needs a geo-referenced terrain "
                  f"(terrain: {{dem: {{path: ...}}}}); the {terrain_section.kind} terrain lies nowhere on the Earth")


def _check_overlays(b: Builder, render: RenderSection, terrain_section: TerrainSection) -> None:
    """An overlay none of whose features lies on a DEM terrain (a wrong CRS, swapped lon/lat) is a problem at its
    path: it would draw nothing (the file's header bounds against the terrain's grid; both cheap)."""
    overlays = getattr(render.renderer, "overlays", ()) or ()
    if not overlays or not callable(getattr(terrain_section.source, "grid", None)):
        return
    from terrain.errors import TerrainError
    from terrain.geo.vectors import file_off_terrain

    try:
        grid = terrain_section.source.grid()
    except (TerrainError, OSError):
        return  # the terrain's own validate names what is wrong with its files
    extent = (0.0, 0.0, (grid.nx - 1) * grid.spacing, (grid.ny - 1) * grid.spacing)
    for i, overlay in enumerate(overlays):
        problem = file_off_terrain(overlay.path, grid.georef, extent, layer=overlay.layer)
        if problem:
            b.fail(f"render.overlays[{i}].path", problem)


def _check_geo_near(b: Builder, cam: CameraSection, source) -> None:
    """A geo keyframe farther outside the terrain than the terrain's own size (a typo in a longitude, swapped
    lon/lat) is a problem at its position: the flight would see nothing of it."""
    import math

    from terrain.errors import TerrainError

    try:
        grid = source.grid()  # the files' headers only
    except (TerrainError, OSError, AttributeError):
        return  # the terrain's own validate names what is wrong with its files
    from terrain.geo import lonlat_to_local

    w, h = (grid.nx - 1) * grid.spacing, (grid.ny - 1) * grid.spacing
    reach = max(w, h)
    for i in cam.geo_keyframes():
        lon, lat = cam.keyframes[i].position[:2]
        try:
            x, y = (float(v) for v in lonlat_to_local(grid.georef, lon, lat))
        except (TerrainError, TypeError, ValueError):
            continue  # the keyframe's own validate names a bad position
        off = max(-x, x - w, -y, y - h, 0.0) if math.isfinite(x) and math.isfinite(y) else float("inf")
        if off > reach:
            b.fail(f"camera.keyframes[{i}].position",
                   f"[{lon:g}, {lat:g}] lies {off / 1000:.0f} km outside the terrain, which is {w / 1000:.1f} × "
                   f"{h / 1000:.1f} km; expected a place within its size of it (are longitude and latitude swapped, or "
                   f"a sign lost?)")


def _check_views(b: Builder, view: ViewSection, fovs: tuple[float, ...], frames: tuple[int, ...] | None) -> None:
    """What the rig makes of the path's cameras, before anything renders: the views it can build
    at the path's widest and narrowest field of view, their sizes, and the task count.

    The plan holds a task per view per frame in memory (about 2 kB each), so their number is bounded.
    """
    from projections import Camera, ProjectionError
    from projections.rigs import MAX_IMAGE_SIDE

    per_frame = None
    for fov in sorted({min(fovs), max(fovs)}) if fovs else (90.0,):
        try:
            views = view.rig.views(Camera(fov=fov))
        except (ProjectionError, ValueError, ArithmeticError) as exc:
            b.fail(f"view.{view.kind}", f"with the camera path's {fov:g} degree field of view: {exc}")
            return
        per_frame = len(views)
        for v in views:
            w, h = v.camera.width, v.camera.height
            if max(w, h) > MAX_IMAGE_SIDE:
                b.fail(f"view.{view.kind}", f"with the camera path's {fov:g} degree field of view the {v.name} view "
                                            f"is {w}x{h} pixels, more than the limit of {MAX_IMAGE_SIDE} a side")
                return
    if frames and per_frame and len(frames) * per_frame > MAX_RENDER_TASKS:
        b.fail("frames", f"{len(frames)} frames × {per_frame} views per frame ({view.kind}) make {len(frames) * per_frame} "
                         f"render tasks, more than the limit of {MAX_RENDER_TASKS} per job; split the job")


def _check_rays(b: Builder, view: ViewSection, render: RenderSection) -> None:
    """A rig whose views trace per-pixel rays (the ODS rigs' direct route) needs a renderer that traces them
    (a true ``RAYS`` class attribute, as the builtin renderer's); a pinhole-only one (Terragen) needs the slit
    route, or it would fail at render time."""
    from projections import Camera, ProjectionError

    if getattr(render.renderer, "RAYS", False):
        return
    try:
        views = view.rig.views(Camera())
    except (ProjectionError, ValueError, ArithmeticError):  # the view's own problem, reported by _check_views
        return
    if not any(getattr(v.camera, "rays", None) is not None for v in views):
        return
    pinhole = f"the {render.engine} renderer renders pinhole views only, and this view's images have per-pixel rays"
    if "method" in getattr(type(view.rig), "__dataclass_fields__", {}):
        b.fail(f"view.{view.kind}.method", f"{pinhole} (method: direct): give method: slit (narrow pinhole tiles "
                                           "joined by the assembly), or engine: builtin")
    else:
        b.fail(f"view.{view.kind}", f"{pinhole}, and the {view.kind} view has no slit route in jobs: use engine: "
                                    "builtin (or, for an ODS panorama, view: {ods: {method: slit}})")


def _frame_images(parts: dict):
    """What the job makes of each frame, for the ``deliver:`` checks (None when view or render is bad)."""
    from projections import ProjectionError

    if "view" not in parts or "render" not in parts:
        return None
    try:
        return deliver.frame_images(parts["view"], parts["render"])
    except (ProjectionError, ValueError, ArithmeticError):  # the view's own problem, reported by _check_views
        return None


def load_spec(path: str | os.PathLike, renderers: Mapping[str, type]) -> Spec:
    """Read and validate a YAML job spec; raise SpecValidationError listing every problem."""
    path = os.path.abspath(os.fspath(path))
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecValidationError([Problem("", f"cannot read the spec: {exc.strerror or exc}", path)]) from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecValidationError([Problem("", f"the file is larger than {MAX_SPEC_BYTES} bytes, the most a spec may be; "
                                               "is it a spec?", path)])
    return parse_spec(decode_spec_bytes(data, path), path, renderers)


def parse_spec(text: str, path: str, renderers: Mapping[str, type]) -> Spec:
    """Validate YAML text as the spec file ``path`` (relative paths resolve from its directory)."""
    import projections
    import terrain

    located = load_located(text, path)
    b = Builder(located, os.path.dirname(os.path.abspath(path)))
    doc = located.data
    if not isinstance(doc, dict):
        b.fail("", "expected a mapping of sections (name, output, frames, terrain, camera, view, render)")
        raise SpecValidationError(b.problems)
    for key in doc:
        if key not in TOP_LEVEL_KEYS:
            b.fail(str(key), "unknown section" + (suggest(key, TOP_LEVEL_KEYS) or f" (expected one of: {', '.join(TOP_LEVEL_KEYS)})"))
    parts: dict[str, Any] = {}

    def section(key: str, make, required: bool = True) -> None:
        if key not in doc:
            if required:
                b.fail(key, "missing required section")
            return
        try:
            parts[key] = make(doc[key])
        except _Invalid:
            pass

    def make_name(v):
        v = b.convert(v, str, "name")
        if not _NAME.match(v):
            b.fail("name", f"expected letters, digits, '_', '-' or '.', starting with a letter or digit, got {_show(v)}")
            raise _Invalid
        return v

    def make_frames(v):
        if isinstance(v, list) and v and all(isinstance(f, int) and not isinstance(f, bool) for f in v):
            v = ",".join(str(f) for f in v)  # a YAML list of frame numbers
        if not isinstance(v, (int, str)) or isinstance(v, bool):
            shown = repr(v) if len(repr(v)) <= 60 else _show(v)
            b.fail("frames", f"expected a frame range such as '0-47', '0-100x4' or '1,5,9-12', got {shown}")
            raise _Invalid
        try:
            frames = parse_frames(v)
        except FrameCountError as exc:
            b.fail("frames", f"{_show(exc.text) if len(exc.text) <= 40 else 'the range'} {exc.message} frames per job")
            raise _Invalid from None
        except FrameRangeError as exc:
            b.fail("frames", f"expected a frame range such as '0-47', '0-100x4' or '1,5,9-12': {exc.message}")
            raise _Invalid from None
        if min(frames) < 0:
            b.fail("frames", f"expected frame numbers of 0 or more, got {min(frames)}")
            raise _Invalid
        return frames

    def make_terrain(v):
        erode, ok = [], True
        if isinstance(v, dict) and v.get("erode") is not None:  # checked whatever the source's problems
            steps = v["erode"]
            steps = steps if isinstance(steps, list) else [steps]
            for i, step in enumerate(steps):
                p = f"terrain.erode[{i}]" if isinstance(v["erode"], list) else "terrain.erode"
                try:
                    erode.append(b.build_choice(terrain.ERODERS, step, p, "erosion model"))
                except _Invalid:
                    ok = False
        kind, source = b.build_choice(terrain.SOURCES, v, "terrain", "terrain source", extra=("erode",))
        if not ok:
            raise _Invalid
        return TerrainSection(kind, source, tuple(erode))

    def make_view(v):
        kind, rig = b.build_choice(projections.RIGS, v, "view", "view")
        return ViewSection(kind, rig)

    def make_render(v):
        if not isinstance(v, dict):
            b.fail("render", "expected a mapping (engine, format, settings)")
            raise _Invalid
        ok = True
        engine = v.get("engine", "builtin")
        if not isinstance(engine, str):
            b.fail("render.engine", f"expected the name of a renderer ({', '.join(renderers)}), got {_show(engine)}")
            ok = False
        elif engine not in renderers:
            b.fail("render.engine", unknown_name("renderer", engine, renderers))
            ok = False
        fmt = v.get("format", "exr")
        if not isinstance(fmt, str):
            b.fail("render.format", f"expected the name of an image format ({', '.join(IMAGE_EXTENSIONS)}), got {_show(fmt)}")
            ok = False
        elif fmt not in IMAGE_EXTENSIONS:
            b.fail("render.format", unknown_name("image format", fmt, IMAGE_EXTENSIONS))
            ok = False
        if not ok and not (isinstance(engine, str) and engine in renderers):
            raise _Invalid  # the settings cannot be checked without knowing the engine
        try:  # a lazy registry imports the renderer's settings module only now
            settings_cls = renderers[engine]
        except (ImportError, AttributeError) as exc:  # its module, or a library it needs, is missing
            b.fail("render.engine", f"the renderer '{engine}' cannot be loaded: {exc}")
            raise _Invalid from None
        settings = b.build(settings_cls, {k: x for k, x in v.items() if k not in ("engine", "format", "passes")},
                           "render")
        passes = v.get("passes", ["rgb", "alpha"])
        if not isinstance(passes, list) or not all(isinstance(p, str) for p in passes):
            b.fail("render.passes", f"expected a list of pass names such as [rgb, alpha, depth], got {_show(passes)}")
            raise _Invalid
        if not ok:
            raise _Invalid
        section = RenderSection(engine, fmt, settings, tuple(passes))
        for key, message in section.validate():
            b.fail(f"render.{key}", message)
        return section

    section("name", make_name)
    output_default = None
    if "output" not in doc and "name" in parts:
        output_default = os.path.join("renders", parts["name"])
    # Without output the name gives it: a bad name is one problem, not also a missing output.
    section("output", lambda v: b.convert(v, str, "output", is_path=True), required="name" not in doc)
    if "output" not in parts and output_default is not None:
        parts["output"] = b._resolve(output_default)
    tgs_frames = isinstance(doc.get("camera"), dict) and doc["camera"].get("tgs") and "frames" not in doc
    section("frames", make_frames, required=not tgs_frames)
    section("terrain", make_terrain)
    section("camera", lambda v: b.build(CameraSection, v, "camera"))
    section("view", make_view)
    section("render", make_render, required=False)
    if "render" not in doc and "builtin" in renderers:
        parts["render"] = RenderSection("builtin", "exr", renderers["builtin"]())
    section("cluster", lambda v: b.build(ClusterSection, v, "cluster"), required=False)
    section("execution", lambda v: b.build(ExecutionSection, v, "execution"), required=False)
    section("deliver", lambda v: deliver.build_deliver(b, v, _frame_images(parts)), required=False)
    section("qc", lambda v: deliver.build_qc(b, v), required=False)

    if "output" in parts and os.path.exists(parts["output"]) and not os.path.isdir(parts["output"]):
        b.fail("output", f"expected a directory, but {parts['output']} is a file")
    cam = parts.get("camera")
    if cam is not None and cam.tgs and not os.path.isfile(cam.tgs):
        b.fail("camera.tgs", f"no such file: {cam.tgs}" if not os.path.exists(cam.tgs) else f"not a file: {cam.tgs}")
    elif cam is not None and cam.tgs:
        _check_tgs(b, cam, parts)
    elif cam is not None:
        parts["camera_span"] = cam.span()
        parts["camera_fovs"] = cam.fovs()
    fovs, span = parts.pop("camera_fovs", ()), parts.pop("camera_span", None)  # checks' inputs, not Spec fields
    if cam is not None and not cam.tgs and cam.geo_keyframes() and "terrain" in parts:
        _check_geo(b, cam, parts["terrain"])
    if "render" in parts and "terrain" in parts:
        _check_overlays(b, parts["render"], parts["terrain"])
    if "view" in parts:
        _check_views(b, parts["view"], fovs, parts.get("frames"))
        if "render" in parts:
            _check_rays(b, parts["view"], parts["render"])
    if cam is not None and span is not None and "frames" in parts:
        _check_span(b, cam, parts["frames"], span, parts.get("terrain"))
    if b.problems:
        raise SpecValidationError(sorted(b.problems, key=lambda p: p.line or 0))  # in file order
    return Spec(file=os.path.abspath(path), **parts)
