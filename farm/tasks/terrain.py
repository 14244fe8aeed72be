"""The terrain task: build the spec's heightfield (source, then erosion) and write it as float EXR."""
from __future__ import annotations

import terrain

from .paths import output_path

__all__ = ["run_terrain"]


def run_terrain(task, root: str) -> dict:
    """Build ``task.params["source"]``, apply each ``(name, eroder)`` of ``params["erode"]`` in order, write it.

    Every eroder appends its report to ``metadata["erosion"]`` (a list, one
    entry per step); the task returns those entries, each tagged with the
    step's name, as small metadata for the journal.
    """
    source = task.params["source"]
    hf = source.build(task.params.get("mu"))
    steps: list[dict] = []
    for name, eroder in task.params.get("erode", ()):
        before = len(hf.metadata.get("erosion", ()) or ())
        hf = eroder.apply(hf)
        reports = list(hf.metadata.get("erosion", ()) or ())[before:]
        steps.append({"model": name, **(dict(reports[-1]) if reports else {})})
    terrain.write_heightfield(output_path(root, task.outputs[0]), hf)
    lo, hi = hf.height_range()
    return {"shape": list(hf.shape), "spacing": hf.spacing, "range": [lo, hi], **({"erosion": steps} if steps else {})}
