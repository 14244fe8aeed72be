"""The render task: one view of one frame, through the spec's renderer."""
from __future__ import annotations

import os

from ..renderers import RenderRequest
from .paths import input_path, output_path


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
    )
    renderer.render(request)
    return {"view": task.params["view"]}
