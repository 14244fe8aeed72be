"""The render task: one view of one frame, through the spec's renderer.

A view that an assembly reads later (a cube face, a wide stereo eye) is the
renderer's own EXR with every pass it has. A frame the job delivers (a mono
or stereo frame, a cube face the user keeps) is written with the passes the
job chose (``task.params["passes"]``, the spec's ``render.passes``) in the
layout of its format, by ``projections.imageio.write_frame``. Renderers that
hand over their passes as arrays (``render_layers``, as the builtin one does)
are written straight from memory; any other renders an EXR beside the job's
views first, which is then converted.
"""
from __future__ import annotations

import dataclasses
import os

from projections.errors import ImageIOError
from projections.imageio import DEFAULT_PASSES, layers_of, read_image, write_frame

from ..errors import TaskInputError
from ..renderers import RenderRequest
from ..renderers.request import supports_rays
from .paths import input_path, output_path
from .qc import frame_qc

__all__ = ["run_render"]


def _metadata(task, request: RenderRequest) -> dict:
    cam = request.camera
    return {"software": f"tgs-farm {task.params.get('engine') or type(task.params['renderer']).__name__}",
            "frame": int(request.frame), "view": str(request.view), "fov": float(cam.fov),
            "camera": f"{cam.position} h={cam.heading} p={cam.pitch} b={cam.bank} shift={cam.shift}"}


def run_render(task, root: str) -> dict:
    renderer = task.params["renderer"]
    out = output_path(root, task.outputs[0])
    log = os.path.join(root, "logs", f"{task.id}.render.log")
    request = RenderRequest(
        terrain=input_path(root, task.inputs[0]),
        camera=task.params["camera"],
        frame=task.frame if task.frame is not None else 0,
        view=task.params["view"],
        output=out,
        log=log,
        timeout=task.params.get("timeout"),
        sun=task.params.get("sun"),
        clouds=task.params.get("clouds"),
    )
    if getattr(request.camera, "rays", None) is not None and not supports_rays(renderer):
        raise TaskInputError("<params>", f"view '{request.view}' has per-pixel rays (an ODS image), which the "
                                         f"{task.params.get('engine') or type(renderer).__name__} renderer cannot "
                                         "render; use the rig's method: slit")
    if task.intermediate:  # an assembly reads it: everything the renderer has
        renderer.render(request)
        return {"view": task.params["view"]}
    passes = tuple(task.params.get("passes") or DEFAULT_PASSES)
    half = bool(getattr(renderer, "half", False))
    render_layers = getattr(renderer, "render_layers", None)
    if render_layers is not None:
        layers = render_layers(request)
    else:
        raw = os.path.join(root, "views", f"{task.id}.raw.exr")
        try:
            renderer.render(dataclasses.replace(request, output=raw))
            layers = layers_of(read_image(raw))
        finally:
            if os.path.exists(raw):
                os.unlink(raw)
    stats = _frame_qc(task, layers)  # journaled with the frame (delivery.qc)
    try:
        # a ray image's own matte (an ODS dome's circle) comes premultiplied, as an assembled dome's does
        write_frame(out, layers, passes, _metadata(task, request), half=half, premultiplied="alpha" in layers)
    except ImageIOError as exc:
        raise TaskInputError(exc.path, exc.message) from None
    return {"view": task.params["view"], "passes": list(passes), **({"qc": stats} if stats is not None else {})}


def _frame_qc(task, layers) -> dict | None:
    """``frame_stats`` of the delivered colour, over the pixels its own matte keeps (an ODS dome's circle)."""
    if "rgb" not in layers:
        return None
    alpha = layers.get("alpha")
    return frame_qc(task, layers["rgb"], None if alpha is None else alpha.reshape(alpha.shape[:2]) > 0)
