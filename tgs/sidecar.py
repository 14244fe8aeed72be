"""The sidecar ``<stem>.views.json``: which image each script renders, with its camera and crop.

A farm (or ``farm stitch --sidecar``) reads it to know what to render and how
to crop widened stereo eyes; docs/tgs.md describes the fields.
"""
from __future__ import annotations

import json
import math

from projections.camera import zoom_to_fov

from .options import InterpOptions

__all__ = ["sidecar", "sidecar_name", "sidecar_text"]


def _num(x: float | None):
    return None if x is None or not math.isfinite(x) else x


def sidecar(images, opts: InterpOptions, file: str | None, stem: str, no_position: bool) -> dict:
    """The sidecar of a run: its source, options, and one entry per image (camera, crop, script and frame)."""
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
            "image": im.name, "image_path": im.path, "script": im.script, "script_frame": s.frame, "frame": im.frame,
            "view": im.view, "camera": cam, "render_width": im.render_width,
            "final_width": opts.width if im.crop else None,
            "crop": list(im.crop) if im.crop else None, "zero_parallax_tu": _num(im.zero_parallax),
        })
    return {
        "source": str(file) if file else None, "stem": stem, "spacing": opts.spacing,
        "options": {"tweens": opts.tweens, "cube": opts.cube, "eye_separation": opts.eye_separation,
                    "pitch_offset": opts.pitch_offset, "split": opts.split, "height": opts.height,
                    "width": opts.width, "zero_parallax": opts.zero_parallax, "interp": opts.interp,
                    "constant_speed": opts.constant_speed},
        "notes": "positions: metres (position_m) and terrain units (position_tu); image is the file name Terragen "
                 "writes without its extension, image_path the same with the InitAnim base's directory; crop is "
                 "[left, right] columns to drop after rendering",
        "images": out,
    }


def sidecar_name(stem: str) -> str:
    """The sidecar's file name, ``<stem>.views.json``."""
    return f"{stem}.views.json"


def sidecar_text(sidecar: dict) -> str:
    """The sidecar as JSON, one image per line (json's indent would use its pure-Python encoder: 5× slower)."""
    head = [f" {json.dumps(k)}: {json.dumps(v, allow_nan=False)}" for k, v in sidecar.items() if k != "images"]
    images = ",\n".join("  " + json.dumps(im, allow_nan=False) for im in sidecar["images"])
    return "{\n" + ",\n".join(head + [f' "images": [\n{images}\n ]']) + "\n}\n"
