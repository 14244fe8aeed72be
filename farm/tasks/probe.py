"""The probe task: writes a small text file, after sleeping, or fails on purpose.

It exercises the farm itself — retries, timeouts, dead workers, resume,
overhead — with real tasks and no renderer, as Flamenco's sleep and echo
commands do. Params: ``seconds`` (sleep), ``fail`` (always raise a retryable
failure), ``fail_until`` (raise while fewer than this many attempts are
recorded in ``OUTPUT/.farm/probe-attempts/``), ``hang`` (sleep forever),
``error`` (raise that builtin exception, e.g. ``"ValueError"``: a
deterministic error), ``write_seconds`` (sleep halfway through writing, with
the temporary file open), ``text`` (what to write), ``empty`` (write an empty
file: an output that fails verification).
"""
from __future__ import annotations

import builtins
import os
import time

from projections.files import atomic_path

from .paths import output_path


class ProbeFailure(RuntimeError):
    """The failure a probe task was asked for; transient by design, so it is retried."""

    retryable = True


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
    if p.get("error"):
        raise getattr(builtins, p["error"])(f"probe {task.id} raised {p['error']} on purpose")
    for rel in task.outputs:
        text = "" if p.get("empty") else f"{task.id} {p.get('text', '')}\n"
        with atomic_path(output_path(root, rel)) as tmp, open(tmp, "w") as fh:
            fh.write(text[: len(text) // 2])
            fh.flush()
            if p.get("write_seconds"):
                time.sleep(float(p["write_seconds"]))
            fh.write(text[len(text) // 2:])
    return {"attempt": attempts}
