"""The probe task: writes a small text file, after sleeping, or fails on purpose.

It exercises the farm itself — retries, timeouts, dead workers, resume,
overhead — with real tasks and no renderer, as Flamenco's sleep and echo
commands do. Params: ``seconds`` (sleep), ``fail`` (always raise),
``fail_until`` (raise while fewer than this many attempts are recorded in
``OUTPUT/.farm/probe-attempts/``), ``hang`` (sleep forever).
"""
from __future__ import annotations

import os
import time

from .paths import output_path


class ProbeFailure(RuntimeError):
    """The failure a probe task was asked for."""


def run_probe(task, root: str) -> dict:
    p = task.params
    marks = os.path.join(root, ".farm", "probe-attempts")
    os.makedirs(marks, exist_ok=True)
    mark = os.path.join(marks, task.id)
    with open(mark, "a") as fh:
        fh.write(f"{os.getpid()}\n")
    attempts = sum(1 for _ in open(mark))
    if p.get("hang"):
        while True:
            time.sleep(1)
    if p.get("seconds"):
        time.sleep(float(p["seconds"]))
    if p.get("fail") or attempts < int(p.get("fail_until", 0)):
        raise ProbeFailure(f"probe {task.id} asked to fail (attempt {attempts})")
    for rel in task.outputs:
        out = output_path(root, rel)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + f".tmp{os.getpid()}"
        with open(tmp, "w") as fh:
            fh.write(f"{task.id} {p.get('text', '')}\n")
        os.replace(tmp, out)
    return {"attempt": attempts}
