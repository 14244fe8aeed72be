"""The terrain task: build the spec's heightfield (source, then erosion) and write it as float EXR."""
from __future__ import annotations

import terrain

from .paths import output_path


def run_terrain(task, root: str) -> dict:
    source = task.params["source"]
    hf = source.build(task.params.get("mu"))
    notes = {}
    for name, eroder in task.params.get("erode", ()):
        hf = eroder.apply(hf)
        notes[name] = dict(getattr(hf, "metadata", {}).get("erosion", {}) or {})
    terrain.write_heightfield(output_path(root, task.outputs[0]), hf)
    lo, hi = hf.height_range()
    return {"shape": list(hf.shape), "spacing": hf.spacing, "range": [lo, hi], **({"erosion": notes} if notes else {})}
