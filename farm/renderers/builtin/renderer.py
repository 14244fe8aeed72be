"""The built-in renderer's implementation: numba kernels driven per view (the settings live in :mod:`.settings`)."""
from __future__ import annotations

import math
import os
import threading
import weakref

import numpy as np

from projections.camera import Camera
from terrain.heightfield import Heightfield

from ..errors import RenderError
from ..request import RenderRequest
from . import kernel as K
from . import layout as L
from .drape import ramp_block, segment_block
from .drawings import Drawings, drawings_for
from .ortho import orthophoto_on_grid
from .scene import EARTH_RADIUS, Prepared, cached_terrain, curved_terrain, prepare, styled_terrain
from .clouds import settings_cloud_offset
from .detail import detail_block
from .settings import BuiltinRenderer
from .sky import sky_params, sky_radiance, sky_table, sun_colour, sun_direction
from .styles import ramp_colours
from terrain.geo.features import SegmentSet, srgb_to_linear
from .sunmap import NO_BOUNDS, build_sun_bounds

__all__ = ["BuiltinRenderer", "render_heightfield", "render_layers", "sample_offsets", "warm_up", "write_passes"]

# One parallel kernel at a time per process: numba's workqueue threading layer (used where
# neither OpenMP nor TBB is present) aborts on concurrent launches, and each launch already
# uses every numba thread, so dask threads queueing here lose nothing.
_KERNEL_LOCK = threading.Lock()


def render_layers(settings: BuiltinRenderer, request: RenderRequest) -> dict[str, np.ndarray]:
    """:meth:`BuiltinRenderer.render_layers`: render ``request`` to linear passes by name, logging the timings."""
    import time

    start = time.perf_counter()
    prepared = cached_terrain(request.terrain)
    loaded = time.perf_counter()
    hyps = settings.style.hypsometric
    if hyps is not None and hyps.legend:
        write_legend(os.path.join(os.path.dirname(os.path.abspath(request.output)), "legend.png"), settings,
                     prepared.hf)
    passes = render_heightfield(prepared, request.camera, settings, sun=request.sun, clouds=_cloud_offset(settings, request))
    rendered = time.perf_counter()
    if request.log:
        cam = request.camera
        line = (f"builtin: frame {request.frame} view {request.view} {cam.width}x{cam.height} "
                f"{settings.samples} spp: terrain {loaded - start:.2f} s, render {rendered - loaded:.2f} s "
                f"-> {request.output}\n")
        try:
            os.makedirs(os.path.dirname(os.path.abspath(request.log)), exist_ok=True)
            with open(request.log, "a") as f:
                f.write(line)
        except OSError:
            pass  # the log is a courtesy; the image is what the task promised
    layers = {"rgb": passes["rgb"], "coverage": passes["alpha"], "depth": passes["depth"], "normal": passes["normal"]}
    if "inside" in passes:  # a ray image (rays.py): its own matte, a fisheye's circle
        layers["alpha"] = passes["inside"]
    return layers


def write_legend(path: str, settings: BuiltinRenderer, hf: Heightfield) -> None:
    """The hypsometric tint's legend as a PNG, atomically; left alone when the one there shows the same ramp
    over the same heights (its ``tgsfarm:legend`` attribute), so the frames of a job write it once."""
    from projections.imageio import read_image, write_image

    from .styles import legend_image

    hyps = settings.style.hypsometric
    lo, hi = hf.height_range()
    lo = hyps.low if hyps.low is not None else lo
    hi = hyps.high if hyps.high is not None else hi
    key = repr((hyps.ramp, round(lo, 3), round(hi, 3), settings.style.contours and settings.style.contours.interval))
    if os.path.exists(path):
        try:
            if read_image(path).metadata.get("tgsfarm:legend") == key:
                return
        except Exception:  # noqa: BLE001 - an unreadable legend is written again
            pass
    img = legend_image(hyps, lo, hi, contours=settings.style.contours)
    try:  # the legend is already display-encoded (sRGB): written as it is, atomically
        write_image(path, img.astype(np.float32), ("R", "G", "B", "A"),
                    {"software": "tgs-farm builtin renderer: tint legend", "tgsfarm:legend": key})
    except Exception as exc:
        raise RenderError(f"cannot write the legend: {exc}", path=path) from exc


def sample_offsets(n: int) -> np.ndarray:
    """(n, 2) sub-pixel offsets in pixels, the first the centre; the rest an R2 low-discrepancy set."""
    k = np.arange(n, dtype=np.float64)
    g = 1.32471795724474602596  # plastic number: Roberts' R2 sequence
    out = np.stack([(0.5 + k / g) % 1.0, (0.5 + k / g**2) % 1.0], axis=1) - 0.5
    out[0] = 0.0
    return out


def _ambient(sky: np.ndarray) -> np.ndarray:
    """Cosine-weighted mean sky radiance over the upper hemisphere (the sky light on level ground)."""
    n = 256
    k = np.arange(n) + 0.5
    r = np.sqrt(k / n)  # cosine-weighted disc → hemisphere
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    acc = np.zeros(3)
    for ri, ph in zip(r, phi):
        acc += sky_radiance(sky, ri * math.cos(ph), ri * math.sin(ph), math.sqrt(max(1.0 - ri * ri, 0.0)))
    return acc / n


_CMAPS: dict[tuple, np.ndarray] = {}


_ALBEDO: "weakref.WeakKeyDictionary[Prepared, tuple[bytes, np.ndarray]]" = weakref.WeakKeyDictionary()


def _albedo_table(prep: Prepared, P: np.ndarray, cmap: np.ndarray) -> np.ndarray:
    """Per-grid-point albedo for these settings, remembered per terrain (the last settings only)."""
    if P[K.HAS_CMAP] > 0.5:
        return np.zeros((2, 2, 3), np.float32)  # the colour map is sampled per pixel instead
    key = P[: K.NPARAMS].tobytes()  # the materials read only these (not the styles, blocks, pixel angle)
    got = _ALBEDO.get(prep)
    if got is None or got[0] != key:
        got = (key, K.albedo_grid(prep.accel.heights, prep.normals, P, cmap))
        _ALBEDO[prep] = got
    return got[1]


_SUN_BOUNDS: "weakref.WeakKeyDictionary[Prepared, dict[bytes, np.ndarray]]" = weakref.WeakKeyDictionary()


def _sun_bounds(prep: Prepared, settings: BuiltinRenderer, P: np.ndarray, pixels: int) -> np.ndarray:
    """The shadow rays' sun bounds for this terrain and sun, remembered per terrain (the last two suns).

    Built only where it pays: when the frame traces at least a tenth as many
    rays as the terrain has cells (the choice depends on the task alone, and
    either way the shadows are the same).
    """
    if not (settings.shadows and settings.shadow_bounds) or pixels * 10 < prep.accel.heights.size:
        return NO_BOUNDS
    sun = P[K.SUN_X : K.SUN_Z + 1].copy()
    key = sun.tobytes()
    got = _SUN_BOUNDS.setdefault(prep, {})
    sb = got.get(key)
    if sb is None:
        if len(got) >= 2:
            got.clear()
        sb = got[key] = build_sun_bounds(prep.accel.heights, float(prep.hf.spacing), tuple(sun))
    return sb


_SKY_TABLES: dict[bytes, np.ndarray] = {}


def _sky_table(sky: np.ndarray) -> np.ndarray:
    """The sky's lookup table for haze colour, remembered for the last few suns."""
    key = sky.tobytes()
    got = _SKY_TABLES.get(key)
    if got is None:
        if len(_SKY_TABLES) > 8:
            _SKY_TABLES.clear()
        got = _SKY_TABLES[key] = sky_table(sky, 128)
    return got


def _mask(path: str) -> np.ndarray:
    """A water mask image as (rows from south, columns) float32 in [0, 1] (its first channel)."""
    from projections.imageio import read_image

    key = ("mask", path, os.stat(path).st_mtime_ns)
    got = _CMAPS.get(key)
    if got is None:
        try:
            img = read_image(path)
        except Exception as exc:
            raise RenderError(f"cannot read the water mask: {exc}", path=path) from exc
        got = np.ascontiguousarray(np.clip(img.pixels[::-1, :, 0], 0.0, 1.0), dtype=np.float32)
        if min(got.shape) < 2:
            raise RenderError("the water mask must be at least 2×2 pixels", path=path)
        _CMAPS[key] = got
    return got


def _colormap(path: str) -> np.ndarray:
    from projections.imageio import read_image, srgb_to_linear

    key = (path, os.stat(path).st_mtime_ns)
    got = _CMAPS.get(key)
    if got is None:
        try:
            img = read_image(path)
        except Exception as exc:
            raise RenderError(f"cannot read the colour map: {exc}", path=path) from exc
        px = img.pixels[..., :3] if img.pixels.shape[2] >= 3 else np.repeat(img.pixels[..., :1], 3, axis=2)
        if os.path.splitext(path)[1].lower() not in (".exr", ".hdr"):
            px = srgb_to_linear(px)
        got = np.ascontiguousarray(px[::-1], dtype=np.float32)
        if len(_CMAPS) > 4:
            _CMAPS.clear()
        _CMAPS[key] = got
    return got


def _params(settings: BuiltinRenderer, hf: Heightfield, sun: tuple[float, float] | None, *,
            pixel_angle: float = 0.0, drawings: Drawings | None = None,
            curvature_at: tuple[float, float] | None = None,
            clouds: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(P, sky, ground texture, water mask) for one view of ``hf``.

    ``pixel_angle`` (radians per pixel) sizes the footprint that antialiases drawn lines and keeps
    pixel widths constant on screen; 0 draws them aliased (and pixel-wide lines not at all).
    ``drawings`` default to the settings' (:func:`.drawings.drawings_for`); ``curvature_at`` is the
    ground point the Earth's curvature was applied from (:func:`.scene.curved_terrain`).
    """
    heading, elevation = sun if sun is not None else (settings.sun_heading, settings.sun_elevation)
    sdir = sun_direction(heading, elevation)
    sky = sky_params(sdir, settings.turbidity)
    P = np.zeros(L.NSCALARS, np.float64)
    P[K.SUN_X : K.SUN_Z + 1] = sdir
    P[K.SUN_R : K.SUN_B + 1] = sun_colour(elevation, settings.turbidity) * settings.sun_intensity
    P[K.SHADOWS] = float(settings.shadows)
    hmin, hmax = hf.height_range()
    P[K.HMIN], P[K.HMAX] = hmin, hmax
    P[K.HAS_WATER] = float(settings.water_level is not None)
    P[K.WATER_LEVEL] = settings.water_level if settings.water_level is not None else -1e30
    P[K.HAZE_DENSITY] = 3.0 / settings.haze_distance if settings.haze_distance else 0.0
    P[K.HAZE_HEIGHT] = settings.haze_height
    P[K.HAZE_REF] = hmin
    if settings.snow_line is not None:
        P[K.SNOW_LINE] = settings.snow_line
    else:  # a flat terrain has no snow line
        P[K.SNOW_LINE] = hmin + 0.85 * (hmax - hmin) if hmax - hmin > 1e-3 else 1e30
    P[K.ROCK_COS] = math.cos(math.radians(settings.rock_slope))
    P[K.BEACH] = settings.beach
    P[K.SURROUND] = float(settings.surroundings == "ground")
    P[K.EXPOSURE] = settings.exposure
    P[K.AMB_R : K.AMB_B + 1] = _ambient(sky)
    P[K.SUN_COS] = math.cos(math.radians(settings.sun_size / 2.0))
    # A disc of the sun's true radiance would be ~1e5 units; this keeps it white on screen without
    # letting one sample dominate an antialiased pixel or a resampled dome.
    P[K.SUN_DISC] = 20.0
    cmap = np.zeros((2, 2, 3), np.float32)
    if settings.colormap or settings.orthophoto:
        cmap = _colormap(settings.colormap) if settings.colormap else orthophoto_on_grid(settings.orthophoto, hf)
        ny, nx = hf.shape
        P[K.HAS_CMAP] = 1.0
        P[K.CMAP_SX] = (cmap.shape[1] - 1) / (nx - 1)
        P[K.CMAP_SY] = (cmap.shape[0] - 1) / (ny - 1)
    drawings = drawings_for(hf, settings) if drawings is None else drawings
    if drawings.paint is not None:
        cmap = _painted_texture(cmap, drawings.paint, hf, P)
    P = _styled_params(P, settings, hf, pixel_angle, drawings, curvature_at)
    wmask = np.zeros((2, 2), np.float32)
    if settings.water_mask:
        wmask = _mask(settings.water_mask)
        ny, nx = hf.shape
        P[K.HAS_WMASK] = 1.0
        P[K.WM_SX] = (wmask.shape[1] - 1) / (nx - 1)
        P[K.WM_SY] = (wmask.shape[0] - 1) / (ny - 1)
    # last: the detail and cloud block (detail.py), found from P's end; ``clouds`` the deck's position
    deck = settings.clouds
    P = np.concatenate([P, detail_block(settings.detail, deck, float(hf.spacing),
                                        clouds if clouds is not None else (deck.position if deck else (0.0, 0.0)))])
    return P, sky, cmap, wmask


def _cloud_offset(settings: BuiltinRenderer, request: RenderRequest) -> tuple[float, float] | None:
    """The cloud deck's position for a request: a script's (``request.clouds``), else the settings' at its frame."""
    if settings.clouds is None:
        return None
    given = getattr(request, "clouds", None)
    return tuple(given) if given is not None else settings_cloud_offset(settings.clouds, float(request.frame))


_PAINTED: dict[tuple, np.ndarray] = {}


def _painted_texture(cmap: np.ndarray, paint: np.ndarray, hf: Heightfield, P: np.ndarray) -> np.ndarray:
    """The ground texture with the paint layer in channels 3-6 (at the colour map's resolution when there is
    one, else the grid's), remembered for the last few (colour map, paint) pairs."""
    key = (id(cmap), id(paint), cmap.shape, paint.shape)
    got = _PAINTED.get(key)
    if got is None:
        if P[K.HAS_CMAP] > 0.5 and cmap.shape[:2] != paint.shape[:2]:
            from scipy.ndimage import map_coordinates

            h, w = cmap.shape[:2]
            ny, nx = paint.shape[:2]
            rr, cc = np.meshgrid(np.linspace(0.0, ny - 1.0, h), np.linspace(0.0, nx - 1.0, w), indexing="ij")
            paint = np.stack([map_coordinates(paint[..., c], [rr, cc], order=1) for c in range(4)], axis=-1)
        base = cmap if P[K.HAS_CMAP] > 0.5 else np.zeros(paint.shape[:2] + (3,), np.float32)
        got = np.ascontiguousarray(np.concatenate([base[..., :3], paint], axis=-1), dtype=np.float32)
        if len(_PAINTED) > 3:
            _PAINTED.clear()
        _PAINTED[key] = got
    if P[K.HAS_CMAP] < 0.5:
        P[K.CMAP_SX] = P[K.CMAP_SY] = 1.0
    P[L.HAS_PAINT] = 1.0
    return got


_SEGMENT_BLOCKS: "weakref.WeakKeyDictionary[SegmentSet, tuple[dict, np.ndarray]]" = weakref.WeakKeyDictionary()


def _segment_block(seg: SegmentSet) -> tuple[dict, np.ndarray]:
    """The segments' records and cell grid for ``P``, built once per segment set (not per view)."""
    got = _SEGMENT_BLOCKS.get(seg)
    if got is None:
        got = _SEGMENT_BLOCKS[seg] = segment_block(seg.xy0, seg.xy1, seg.rgba, seg.width, seg.pixels)
    return got


def _styled_params(P: np.ndarray, settings: BuiltinRenderer, hf: Heightfield, pixel_angle: float,
                   drawings: Drawings, curvature_at: tuple[float, float] | None) -> np.ndarray:
    """P with the style's scalars set and its blocks (ramp, segments) appended."""
    style = settings.style
    P[L.PIX_ANGLE] = pixel_angle
    blocks = []

    def append(scalars: dict[int, float], block: np.ndarray, offsets: tuple[int, ...]) -> None:
        base = L.NSCALARS + sum(b.size for b in blocks)
        for k, v in scalars.items():
            P[k] = v + base if k in offsets else v
        blocks.append(block)

    hyps = style.hypsometric
    if hyps is not None:
        lo, hi = hf.height_range()
        lo = hyps.low if hyps.low is not None else lo
        hi = hyps.high if hyps.high is not None else hi
        colours = srgb_to_linear(ramp_colours(hyps.ramp, 256)) * hyps.brightness
        append(*ramp_block(colours, lo, hi), (L.RAMP_OFF,))
        P[L.FLAT] = 1.0
    con = style.contours
    if con is not None:
        P[L.CONT_STEP] = con.interval
        P[L.CONT_INDEX] = con.index
        P[L.CONT_WIDTH] = con.width
        P[L.CONT_INDEX_W] = con.index_width
        P[L.CONT_R : L.CONT_B + 1] = srgb_to_linear(con.colour)
        P[L.CONT_A] = con.opacity
        P[L.CONT_BANDS] = float(con.bands)
    seg = drawings.segments
    if len(seg):
        append(*_segment_block(seg), (L.SEG_OFF, L.GRID_OFF))
    if curvature_at is not None:
        P[L.CURV] = 1.0 / (2.0 * EARTH_RADIUS)
        P[L.CURV_X], P[L.CURV_Y] = curvature_at
    return np.concatenate([P, *blocks]) if blocks else P


def render_heightfield(
    hf: Heightfield | Prepared,
    camera: Camera,
    settings: BuiltinRenderer | None = None,
    sun: tuple[float, float] | None = None,
    offsets: np.ndarray | None = None,
    *,
    drawings: Drawings | None = None,
    clouds: tuple[float, float] | None = None,
) -> dict[str, np.ndarray]:
    """Render one view; pure (no files). Returns linear float32 passes.

    ``clouds`` is the cloud deck's position this frame (metres; default the settings' ``clouds.position``).

    ``drawings`` (segments, paint, labels) replace the ones the settings' overlays and
    mesh style make (:func:`.drawings.drawings_for`).

    ``sun`` (heading, elevation) overrides the settings' sun; ``offsets``
    (S, 2) overrides the sub-pixel sample positions (pixels, in [-0.5, 0.5],
    x right and y down; default ``sample_offsets(settings.samples)``).

    ``rgb`` (H, W, 3), ``alpha`` (H, W) coverage (0 for sky), ``depth`` (H, W)
    distance along the centre ray in metres (inf for sky), ``normal`` (H, W, 3)
    world-space unit normal of the surface (0 for sky).

    Example
    -------
    >>> hf = Heightfield(np.zeros((17, 17), np.float32), spacing=10.0)
    >>> cam = Camera((80.0, 80.0, 50.0), pitch=-90.0, fov=60.0, width=9, height=9)
    >>> p = render_heightfield(hf, cam)
    >>> round(float(p["depth"][4, 4]), 3)  # the centre pixel looks straight down
    50.0
    """
    settings = settings or BuiltinRenderer()
    prep = hf if isinstance(hf, Prepared) else prepare(hf)
    mesh = settings.style.mesh
    prep = styled_terrain(prep, settings.style.terrace, mesh.level if mesh is not None and mesh.draw == "flat" else None)
    if getattr(camera, "rays", None) is not None:  # per-pixel rays (ODS, projections.rays): rays.py
        from .rays import render_ray_camera

        return render_ray_camera(prep, camera, settings, sun, offsets, clouds)
    w, h = camera.width, camera.height
    tan_half = math.tan(math.radians(camera.fov) / 2.0)
    drawings = drawings_for(prep.hf, settings) if drawings is None else drawings
    # the Earth's curvature lowers the ground from the camera's ground point: geometry only, the
    # materials stay those of the terrain as it is
    ground = curved_terrain(prep, *camera.position[:2]) if settings.earth_curvature else prep
    P, sky, cmap, wmask = _params(settings, prep.hf, sun, pixel_angle=2.0 * tan_half / w, drawings=drawings, clouds=clouds,
                                  curvature_at=tuple(camera.position[:2]) if settings.earth_curvature else None)
    P[L.CAM_RX : L.CAM_FZ + 1] = camera.rotation().T.ravel()  # rows: right, up, forward
    if ground is not prep:
        P[K.HMIN] = min(P[K.HMIN], float(ground.accel.heights.min()))  # the surroundings' level
    acc = ground.accel
    offs = sample_offsets(settings.samples) if offsets is None else np.ascontiguousarray(offsets, np.float64).reshape(-1, 2)
    rgb = np.empty((h, w, 3), np.float32)
    alpha = np.empty((h, w), np.float32)
    depth = np.empty((h, w), np.float32)
    normal = np.empty((h, w, 3), np.float32)
    with _KERNEL_LOCK:
        # a curved ground is rebuilt for each camera position: its sun bounds would cost more than they save
        sb = _sun_bounds(ground, settings, P, w * h) if ground is prep else NO_BOUNDS
        K.render_pixels(
            acc.heights, ground.normals, cmap, _albedo_table(prep, P, cmap), wmask, ground.sky_vis, sb, acc.mip, acc.offsets, acc.widths, acc.top,
            float(prep.hf.origin[0]), float(prep.hf.origin[1]), float(prep.hf.spacing), P, sky, _sky_table(sky),
            np.asarray(camera.position, np.float64), np.ascontiguousarray(camera.rotation()),
            tan_half, float(camera.shift[0]), float(camera.shift[1]),
            offs, settings.contrast if settings.adaptive else -1.0, rgb, alpha, depth, normal,
        )
    if drawings.labels:
        from .labels import draw_labels, visible_anchors

        draw_labels(rgb, visible_anchors(drawings.labels, _heights_at(ground), camera, depth), settings.exposure)
    return {"rgb": rgb, "alpha": alpha, "depth": depth, "normal": normal}


def _heights_at(prep: Prepared):
    """Bilinear heights of ``prep``'s surface at local (x, y) arrays (clamped to the grid)."""
    from scipy.ndimage import map_coordinates

    hf = prep.hf

    def at(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        gx = (np.asarray(x) - hf.origin[0]) / hf.spacing
        gy = (np.asarray(y) - hf.origin[1]) / hf.spacing
        return map_coordinates(prep.accel.heights.astype(np.float64), [gy, gx], order=1, mode="nearest")

    return at


def write_passes(path: str, layers: dict[str, np.ndarray], settings: BuiltinRenderer,
                 request: RenderRequest | None = None) -> None:
    """Write a view as ``render()`` does: EXR gets every pass as R G B A Z N.X N.Y N.Z (A the terrain
    coverage, linear: what the farm's assembly reads); PNG/TIFF get sRGB RGB, or RGBA with ``alpha``.

    ``layers`` are :meth:`BuiltinRenderer.render_layers`' passes. A job's own frames are written by
    the farm with the passes it chose (``projections.imageio.write_frame``).
    """
    from projections.imageio import write_frame, write_image

    meta = {"software": "tgs-farm builtin renderer"}
    if request is not None:
        meta.update(view_metadata(request))
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".exr":
            px = np.concatenate([layers["rgb"], layers["coverage"][..., None], layers["depth"][..., None],
                                 layers["normal"]], axis=-1)
            write_image(path, px, ("R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z"), meta, half=settings.half)
        else:
            write_frame(path, layers, ("rgb", "coverage") if settings.alpha else ("rgb",), meta)
    except RenderError:
        raise
    except Exception as exc:
        raise RenderError(f"cannot write the image: {exc}", path=path) from exc


def view_metadata(request: RenderRequest) -> dict:
    """The camera of a rendered view, as image metadata."""
    cam = request.camera
    return {"frame": int(request.frame), "view": str(request.view), "fov": float(cam.fov),
            "camera": f"{cam.position} h={cam.heading} p={cam.pitch} b={cam.bank} shift={cam.shift}"}


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel by rendering a tiny scene.

    A fresh checkout compiles for about 20 CPU-seconds; call this once in the
    client before starting workers so that they all load the cached code
    instead of compiling it side by side.

    Example
    -------
    >>> warm_up()
    """
    hf = Heightfield(np.array([[0.0, 1.0], [2.0, 3.0]], np.float32), spacing=1.0)
    cam = Camera((0.5, -2.0, 4.0), pitch=-45.0, fov=60.0, width=4, height=3)
    render_heightfield(hf, cam, BuiltinRenderer(samples=2, water_level=1.0))
    # the per-pixel ray loop (rays.py: ODS images, motion blur), so an ODS job's workers do not compile it each
    from projections.rays import RayCamera, RayImage

    rays = RayImage("fisheye", 4, 4, eye="L", ipd=0.1)
    render_heightfield(hf, RayCamera(position=cam.position, pitch=-45.0, width=4, height=4, rays=rays),
                       BuiltinRenderer(samples=2, water_level=1.0))
