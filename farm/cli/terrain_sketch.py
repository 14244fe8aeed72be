"""``farm terrain sketch``: strokes drawn over a view (SVG or YAML) become terrain (Watanabe 2004)."""
from __future__ import annotations

import os

import click

from .errors import handle_errors

_CAMERA_KEYS = ("position", "heading", "pitch", "bank", "fov", "width", "height")


def _camera(value: str):
    """A SketchCamera from a YAML file or an inline mapping ``{position: [x, y, z], heading: …}``."""
    import yaml

    from terrain.morph_sources import SketchCamera

    text, where = value, "--camera"
    if os.path.isfile(value):
        with open(value, encoding="utf-8") as fh:
            text, where = fh.read(), value
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise click.BadParameter(f"{where}: not valid YAML: {exc}", param_hint="--camera") from None
    if isinstance(doc, dict) and "camera" in doc and isinstance(doc["camera"], dict):
        doc = doc["camera"]
    if not isinstance(doc, dict):
        raise click.BadParameter(f"{where}: expected a camera file or a mapping such as "
                                 "'{position: [1280, -300, 80], heading: 0, pitch: -3, fov: 60, width: 640, "
                                 "height: 360}'",
                                 param_hint="--camera")
    unknown = sorted(set(doc) - set(_CAMERA_KEYS))
    if unknown:
        raise click.BadParameter(f"{where}: unknown key {unknown[0]!r} (expected {', '.join(_CAMERA_KEYS)})",
                                 param_hint="--camera")
    try:
        pos = tuple(float(v) for v in doc["position"])
        if len(pos) != 3:
            raise ValueError("position needs 3 numbers [x, y, z]")
        cam = SketchCamera(pos, **{k: (int(doc[k]) if k in ("width", "height") else float(doc[k]))
                                   for k in _CAMERA_KEYS[1:] if k in doc})
    except KeyError:
        raise click.BadParameter(f"{where}: position [x, y, z] is required", param_hint="--camera") from None
    except (TypeError, ValueError) as exc:
        raise click.BadParameter(f"{where}: {exc}", param_hint="--camera") from None
    problems = cam.validate()
    if problems:
        raise click.BadParameter(f"{where}: {problems[0][0]}: {problems[0][1]}", param_hint="--camera")
    return cam


@click.command("sketch")
@click.argument("strokes", type=click.Path(dir_okay=False))
@click.option("--camera", "camera", required=True, metavar="FILE|MAPPING",
              help="The view the strokes were drawn over: a YAML file or an inline mapping "
                   "{position: [x, y, z], heading, pitch, bank, fov, width, height} (metres, degrees, pixels).")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="The terrain to write; format by extension (.ter, .exr, .png, .tif, .asc, .r16).")
@click.option("--base", type=click.Path(dir_okay=False), default=None,
              help="Terrain to draw over (any heightfield file); default a flat grid.")
@click.option("--size", type=int, default=257, show_default=True, help="Grid points of the flat base along x.")
@click.option("--rows", type=int, default=None, help="Grid points of the flat base along y (default --size).")
@click.option("--cell", type=float, default=30.0, show_default=True, help="Grid spacing of the flat base (m).")
@click.option("--altitude", type=float, default=0.0, show_default=True, help="Height of the flat base (m).")
@click.option("--noise", "noise_strength", type=float, default=None,
              help="Add Perlin noise of this swing (m) after the strokes (Watanabe §4.3).")
@click.option("--terrain-strength", type=float, default=1.0, show_default=True,
              help="With --noise: how strongly the existing terrain counts; smaller is flatter.")
@click.option("--noise-seed", type=int, default=0, show_default=True, help="With --noise: the noise seed.")
@handle_errors
def command(strokes, camera, out, base, size, rows, cell, altitude, noise_strength, terrain_strength, noise_seed):
    """Turn STROKES (.svg or .yaml, drawn over a frame from --camera) into a terrain.

    Mountain strokes become mountains whose skyline, seen from the camera, is
    the stroke; river strokes carve channels that run downhill; valley strokes
    (concave) carve valleys; smooth strokes smooth the ground they pass over.
    """
    from terrain import write_heightfield
    from terrain.formats import format_for, losses
    from terrain.morph_sources import SketchNoise, SketchSource

    from .terrain import refuse_overlap, with_sidecars

    format_for(out)
    refuse_overlap(with_sidecars(out) if format_for(out).name == "r16" else [out],
                   [strokes, camera if os.path.isfile(camera) else None, *with_sidecars(base)])
    cam = _camera(camera)
    noise = None
    if noise_strength is not None:
        noise = SketchNoise(noise_strength=noise_strength, terrain_strength=terrain_strength, seed=noise_seed)
        bad = noise.validate()
        if bad:
            option = {"noise_strength": "noise", "seed": "noise-seed"}.get(bad[0][0], bad[0][0].replace("_", "-"))
            raise click.BadParameter(bad[0][1], param_hint=f"--{option}")
    if not os.path.isfile(strokes):
        raise click.BadParameter(f"no such file: {strokes}", param_hint="STROKES")
    if base is not None and not os.path.isfile(base):
        raise click.BadParameter(f"no such file: {base}", param_hint="--base")
    src = SketchSource(camera=cam, strokes=strokes, base=base, altitude=altitude, size=size, rows=rows, cell=cell,
                       noise=noise)
    bad = [p for p in src.validate() if p[0] != "strokes"]
    if bad:
        raise click.BadParameter(bad[0][1], param_hint=f"--{bad[0][0]}")
    hf = src.build()
    for lost in losses(hf, out):
        if not lost.startswith("precision"):
            click.echo(f"warning: {out}: not kept: {lost}", err=True)
    write_heightfield(out, hf)
    kinds = [e["kind"] for e in hf.metadata.get("sketch", [])]
    lo, hi = hf.height_range()
    summary = ", ".join(f"{kinds.count(k)} {k}" for k in dict.fromkeys(kinds)) or "no strokes"
    click.echo(f"{out}: {hf.shape[1]}×{hf.shape[0]} at {hf.spacing:g} m, heights {lo:.1f} … {hi:.1f} m ({summary})")
