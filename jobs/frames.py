"""Frame ranges: the one place that parses, formats and chunks them.

Syntax (as OpenCue and Flamenco use it): comma-separated items, each
``N``, ``A-B`` (inclusive), ``A-BxS`` (every S-th frame from A) or ``A-ByS``
(the frames of A-B that A-BxS skips). Order is kept, duplicates are dropped.

Example
-------
>>> parse_frames("1,5,9-12")
(1, 5, 9, 10, 11, 12)
>>> parse_frames("0-10x5")
(0, 5, 10)
>>> format_frames((0, 1, 2, 3, 7, 9, 11))
'0-3,7-11x2'
"""
from __future__ import annotations

import re
from typing import Iterable, Sequence

from .errors import FrameCountError, FrameRangeError

__all__ = ["parse_frames", "format_frames", "chunk_frames", "preview_order", "MAX_FRAMES"]

_ITEM = re.compile(r"^\s*(-?\d{1,18})\s*(?:-\s*(-?\d{1,18})\s*(?:([xy])\s*(\d{1,18}))?)?\s*$")

#: Most frames one range may name (a job, or ``farm stitch --frames``): about 4.6 hours at 60 fps.
MAX_FRAMES = 1_000_000


def parse_frames(text: str | int, limit: int = MAX_FRAMES) -> tuple[int, ...]:
    """Parse a frame range into the frames it names, in order, without duplicates.

    A range naming more than ``limit`` frames is refused before any is listed
    (``0-1000000000`` costs nothing to refuse).
    """
    if isinstance(text, bool):
        raise FrameRangeError(str(text), "expected a frame range such as '0-47', '0-100x4' or '1,5,9-12'")
    if isinstance(text, int):
        return (text,)
    source = str(text)
    if not source.strip():
        raise FrameRangeError(source, "is empty")
    items = []
    total = 0
    for item in source.split(","):
        m = _ITEM.match(item)
        if not m:
            raise FrameRangeError(source, f"cannot read {item.strip()[:40]!r}: expected N, A-B, A-BxS or A-ByS "
                                          "(numbers of up to 18 digits)")
        start = int(m.group(1))
        end = start if m.group(2) is None else int(m.group(2))
        if end < start:
            raise FrameRangeError(source, f"{item.strip()!r} ends before it starts")
        step = int(m.group(4)) if m.group(4) else 1
        if step < 1:
            raise FrameRangeError(source, f"{item.strip()!r}: the step must be at least 1")
        every = len(range(start, end + 1, step))
        count = (end - start + 1 - every) if m.group(3) == "y" else every
        total += count
        if total > limit:
            raise FrameCountError(source, total, limit, at_least=bool(items))
        items.append((start, end, step, m.group(3) == "y"))
    frames: dict[int, None] = {}
    for start, end, step, others in items:
        if not others:
            frames.update(dict.fromkeys(range(start, end + 1, step)))
        elif step > 1:  # step 1 skips nothing, so names nothing; else count >= half the span
            frames.update(dict.fromkeys(f for f in range(start, end + 1) if (f - start) % step))
    if not frames:
        raise FrameRangeError(source, "names no frames")
    return tuple(frames)


def format_frames(frames: Iterable[int]) -> str:
    """The shortest range text (runs of equal steps) that names ``frames`` in order."""
    seq = list(dict.fromkeys(int(f) for f in frames))
    parts: list[str] = []
    i = 0
    while i < len(seq):
        j = i + 1
        if j < len(seq):
            step = seq[j] - seq[i]
            while j + 1 < len(seq) and step > 0 and seq[j + 1] - seq[j] == step:
                j += 1
            if step > 0 and (j - i >= 2 or step == 1):
                parts.append(f"{seq[i]}-{seq[j]}" + (f"x{step}" if step != 1 else ""))
                i = j + 1
                continue
        parts.append(str(seq[i]))
        i += 1
    return ",".join(parts)


def chunk_frames(frames: Sequence[int], size: int) -> list[tuple[int, ...]]:
    """Split frames into consecutive chunks of at most ``size``."""
    if size < 1:
        raise FrameRangeError(format_frames(frames)[:40], f"the chunk size must be at least 1, got {size}")
    frames = tuple(frames)
    return [frames[i : i + size] for i in range(0, len(frames), size)]


def preview_order(frames: Sequence[int], every: int) -> list[int]:
    """Frames reordered so every ``every``-th one comes first (a quick look at the whole shot)."""
    if every <= 1:
        return list(frames)
    first = list(frames[::every])
    seen = set(first)
    return first + [f for f in frames if f not in seen]
