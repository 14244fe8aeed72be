"""Checking outputs: they exist, decode, have the expected size, and are not all one value."""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import numpy as np

from projections.errors import ImageIOError
from projections.imageio import image_format, is_image_path, read_image

__all__ = ["FileRecord", "file_record", "check_output", "Finding", "verify_job"]


@dataclass(frozen=True, slots=True)
class FileRecord:
    """What the journal remembers of an output file."""

    path: str
    size: int
    sha256: str


def file_record(root: str, rel: str) -> FileRecord:
    full = os.path.join(root, rel)
    h = hashlib.sha256()
    with open(full, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return FileRecord(rel, os.path.getsize(full), h.hexdigest())


def check_output(full: str, expect: tuple[int, int] | None = None, allow_constant: bool = False) -> str | None:
    """None when the file at ``full`` is a good output, else the reason it is not."""
    if not os.path.exists(full):
        return "missing"
    if os.path.getsize(full) == 0:
        return "empty file"
    if not is_image_path(full):
        return None
    try:
        image = read_image(full)
    except ImageIOError as exc:
        return f"does not decode ({exc.message})"
    h, w = image.pixels.shape[:2]
    if expect is not None and (w, h) != tuple(expect):
        return f"is {w}x{h}, expected {expect[0]}x{expect[1]}"
    layout = _layout_problem(full, image.channels)
    if layout:
        return layout
    colour = [i for i, c in enumerate(image.channels) if c in ("R", "G", "B", "Y")] or list(range(len(image.channels)))
    pixels = image.pixels[..., colour]
    finite = pixels[np.isfinite(pixels)]
    if not allow_constant and (finite.size == 0 or float(finite.max()) == float(finite.min())):
        return "every pixel has the same value"
    return None


# What image viewers, PIL and ffmpeg read in each integer format: grey, grey+alpha, RGB or RGBA at this depth.
_INTEGER_LAYOUTS = {".png": ("uint8", "8-bit"), ".tif": ("uint16", "16-bit"), ".tiff": ("uint16", "16-bit")}
_NORMAL_CHANNELS = {("Y",), ("Y", "A"), ("R", "G", "B"), ("R", "G", "B", "A")}


def _layout_problem(full: str, channels: tuple[str, ...]) -> str | None:
    """Why a PNG or TIFF output is not in its format's normal layout (None when it is, or for other formats)."""
    ext = os.path.splitext(full)[1].lower()
    if ext not in _INTEGER_LAYOUTS:
        return None
    want, words = _INTEGER_LAYOUTS[ext]
    if tuple(channels) not in _NORMAL_CHANNELS:
        return f"has channels {' '.join(channels)}; a {ext[1:]} frame is RGB or RGBA"
    stored = image_format(full)
    if stored != want:
        return f"stores {stored} pixels; a {ext[1:]} frame is {words}"
    return None


@dataclass(frozen=True)
class Finding:
    """An output that is not as it should be: which task, which file, what is wrong."""

    task: str
    frame: int | None
    path: str
    problem: str


def verify_job(root: str, *, checksums: bool = True, allow_constant: bool = False,
               job: str | None = None) -> tuple[int, list[Finding]]:
    """(outputs checked, findings) for the job in ``root``, from its planned graph and journal.

    Every final output of the planned graph must exist, decode, have the
    expected size, not be constant, and match the size and checksum the
    journal recorded when it was written. A journal without a graph file
    (an older farm) has its journaled outputs checked. ``job`` names the job
    when ``root`` holds several (``farm.status.find_job``).
    """
    from .errors import FarmError
    from .status import load_job
    from .tasks.paths import output_path

    loaded = load_job(root, job)
    root = loaded.root
    tasks = loaded.state.tasks
    if loaded.graph is not None:
        wanted = [(t.id, t.frame, t.outputs, t.expect, t.kind) for t in loaded.graph if not t.intermediate]
    else:
        wanted = [(tid, None, tuple(o.path for o in t.last_done.outputs), None, "")
                  for tid, t in tasks.items() if t.state == "done" and t.last_done is not None]
    findings: list[Finding] = []
    checked = 0
    for tid, frame, outputs, expect, kind in wanted:
        info = tasks.get(tid)
        done = info is not None and info.state == "done" and info.last_done is not None
        journaled = {o.path: o for o in info.last_done.outputs} if done else {}
        for rel in outputs:
            checked += 1
            try:
                full = output_path(root, rel)
            except FarmError as exc:  # a journaled path that leaves OUTPUT
                findings.append(Finding(tid, frame, rel, str(exc)))
                continue
            problem = check_output(full, expect, allow_constant=allow_constant or kind == "terrain")
            if problem is None and rel not in journaled:
                problem = "not recorded as finished in the journal"
            elif problem is None and checksums:
                now = file_record(root, rel)
                if (now.size, now.sha256) != (journaled[rel].size, journaled[rel].sha256):
                    problem = "differs from what was written (size or checksum changed)"
            if problem:
                findings.append(Finding(tid, frame, rel, problem))
    return checked, findings
