"""``farm stitch``: cube faces → dome masters or panoramas, or widened eyes → stereo pairs, on dask."""
from __future__ import annotations

import sys

import click

from .errors import EXIT_INPUT, exit_for, handle_errors


@click.command("stitch")
@click.option("--faces", metavar="PATTERN", help="cube face files, e.g. 'renders/x.%04d.{face}.exr' (face: f r b l t d)")
@click.option("--frames", metavar="RANGE", help="frames, e.g. 0-99, 1-100x2, 1,5,9-12")
@click.option("--to", "to", metavar="PROJECTION", callback=lambda ctx, param, value: _projection(value),
              help="what to assemble the faces into: fisheye, equirect, or any registered projection "
                   "(cylindrical, truncated_fisheye, ...)")
@click.option("--set", "settings", multiple=True, metavar="KEY=VALUE",
              help="with --to other than fisheye/equirect: a setting of that projection (repeatable), "
                   "e.g. --set height=512 --set hfov=180")
@click.option("--size", type=click.IntRange(min=2), help="fisheye side, or panorama width, in pixels")
@click.option("--aperture", type=click.FloatRange(0, 360, min_open=True), default=180.0, show_default=True,
              help="fisheye field of view in degrees")
@click.option("--tilt", type=click.FloatRange(-180, 180), default=0.0, show_default=True,
              help="degrees the dome's zenith leans toward the front (90: forward-looking)")
@click.option("--supersample", type=click.IntRange(min=1), default=1, show_default=True,
              help="samples per output pixel along each axis")
@click.option("--stereo", is_flag=True, help="crop widened L/R eyes into an off-axis stereo pair")
@click.option("--sidecar", type=click.Path(dir_okay=False), help="with --stereo: a tgs_interp *.views.json")
@click.option("--images", type=click.Path(file_okay=False), help="with --sidecar: where the rendered images are")
@click.option("--ext", help="with --sidecar: the images' extension (default: found)")
@click.option("--eyes", metavar="PATTERN", help="with --stereo: eye files, e.g. 'renders/x.%04d.{eye}.exr' (eye: L R)")
@click.option("--width", type=click.IntRange(min=1), help="with --eyes: final width of each eye")
@click.option("--crop", type=click.IntRange(min=0), help="with --eyes: columns to drop from each eye")
@click.option("--fov", type=click.FloatRange(0, 180, min_open=True, max_open=True),
              help="with --eyes --width: final horizontal field of view, to compute the crop")
@click.option("--eye-separation", type=click.FloatRange(min=0), help="with --fov: metres between the eyes")
@click.option("--zero-parallax", type=click.FloatRange(min=0, min_open=True), help="with --fov: metres to the screen plane")
@click.option("--out", metavar="PATTERN", required=True, help="output files, e.g. 'dome.%04d.exr' ({eye} for stereo)")
@click.option("--delete-inputs", is_flag=True, help="delete the faces or wide eyes once their frame is written")
@click.option("--workers", type=click.IntRange(min=1), help="local dask worker processes")
@click.option("--threads", type=click.IntRange(min=1), help="threads per local worker")
@click.option("--scheduler", metavar="ADDRESS", help="an existing dask scheduler instead of a local cluster")
@click.option("--no-progress", is_flag=True, help="no progress bar")
@handle_errors
def command(faces, frames, to, settings, size, aperture, tilt, supersample, stereo, sidecar, images, ext, eyes, width, crop,
            fov, eye_separation, zero_parallax, out, delete_inputs, workers, threads, scheduler, no_progress):
    """Assemble frames rendered elsewhere: cube faces into dome masters (--to fisheye) or panoramas
    (--to equirect), or, with --stereo, widened eyes into a cropped pair. Each frame is verified before it
    replaces an earlier file of its name (a frame that fails is kept as NAME.bad beside it); running the same
    command again does only what is missing.

    \b
      farm stitch --faces 'renders/x.%04d.{face}.exr' --frames 0-99 --to fisheye --size 2048 --out 'dome.%04d.exr'
      farm stitch --stereo --sidecar scripts/flight.views.json --images renders --out 'pair.%04d.{eye}.png'
      farm stitch --stereo --eyes 'w/x.%04d.{eye}.exr' --frames 1-24 --width 1920 --out 'x.%04d.{eye}.exr'
      farm stitch --stereo --eyes 'w/x.%04d.{eye}.exr' --frames 1-24 --width 1920 --fov 60 \\
                  --eye-separation 0.5 --zero-parallax 20 --out 'x.%04d.{eye}.exr'
    """
    from jobs.errors import FrameRangeError
    from jobs.frames import parse_frames

    from ..errors import FarmError
    from ..stitch import plan_faces, plan_stereo, plan_stereo_sidecar, run_stitch

    keep = not delete_inputs
    _finite(aperture=aperture, tilt=tilt, fov=fov, eye_separation=eye_separation, zero_parallax=zero_parallax)
    try:  # the count is bounded (jobs.frames.MAX_FRAMES) before any frame is listed
        frame_list = parse_frames(frames) if frames is not None else None
    except FrameRangeError as exc:
        raise click.BadParameter(str(exc), param_hint="--frames") from None
    try:
        if stereo:
            _refuse(faces=faces, to=to, size=size)
            if settings:
                raise click.UsageError("--set does not go with --stereo")
            numbers = {"fov": fov, "eye_separation": eye_separation, "zero_parallax": zero_parallax}
            if sidecar:
                _refuse(eyes=eyes, width=width, crop=crop, **numbers)
                plan = plan_stereo_sidecar(sidecar, out, images=images, ext=ext, frames=frame_list, keep_eyes=keep)
            else:
                _require(eyes=eyes, frames=frames)
                if any(v is not None for v in numbers.values()):
                    _require(width=width, **numbers)
                    _refuse(crop=crop)
                    crop = _widen_crop(width, fov, eye_separation, zero_parallax)
                if width is None and crop is None:
                    raise click.UsageError("--stereo --eyes needs --width or --crop (or use --sidecar)")
                plan = plan_stereo(eyes, frame_list, out, width=width, crop=crop, keep_eyes=keep)
        else:
            _refuse(sidecar=sidecar, eyes=eyes, width=width, crop=crop, fov=fov, eye_separation=eye_separation,
                    zero_parallax=zero_parallax)
            _require(faces=faces, frames=frames, to=to, size=size)
            plan = plan_faces(faces, frame_list, to, size, out, aperture=aperture, tilt=tilt,
                              supersample=supersample, keep_faces=keep, settings=_settings(settings))
        result = run_stitch(plan, workers=workers, threads=threads, scheduler=scheduler,
                            progress=not no_progress and sys.stderr.isatty())
    except FarmError as exc:  # a bad input file, or a cluster that cannot be started or reached
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_INPUT)
    n = len(plan.graph)
    click.echo(f"{len(result.done)} of {n} frames stitched ({result.skipped} already done) in "
               f"{result.seconds:.1f} s → {plan.root}")
    exit_for(result)


def _projection(name: str | None) -> str | None:
    """``--to``: one of the registered projections (their names come from the registry, nothing is imported)."""
    if name is None:
        return None
    from projections.proj import PROJECTIONS

    if name not in PROJECTIONS:
        raise click.BadParameter(f"unknown projection {name!r} (known: {', '.join(PROJECTIONS.names())})",
                                 param_hint="--to")
    return name


def _settings(items: tuple[str, ...]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"expected KEY=VALUE, got {item!r}", param_hint="--set")
        out[key.strip()] = value.strip()
    return out


def _require(**options) -> None:
    missing = [k for k, v in options.items() if v is None]
    if missing:
        raise click.UsageError(", ".join("--" + m.replace("_", "-") for m in missing) + " required here")


def _refuse(**options) -> None:
    given = [k for k, v in options.items() if v is not None]
    if given:
        raise click.UsageError(", ".join("--" + g.replace("_", "-") for g in given) + " does not go with the options given")


def _finite(**options) -> None:
    """click's FloatRange lets NaN through (every comparison with it is false)."""
    import math

    for name, value in options.items():
        if value is not None and not math.isfinite(value):
            raise click.BadParameter(f"expected a finite number, got {value}", param_hint="--" + name.replace("_", "-"))


def _widen_crop(width: int, fov: float, eye_separation: float, zero_parallax: float) -> int:
    from projections import stereo_widen

    try:
        return stereo_widen(width, fov, eye_separation, zero_parallax).crop
    except (OverflowError, ValueError):  # projections.stereo_widen does not bound its crop yet
        raise click.UsageError(f"--width {width} --fov {fov:g} --eye-separation {eye_separation:g} --zero-parallax "
                               f"{zero_parallax:g}: the crop these give is too large to render") from None
