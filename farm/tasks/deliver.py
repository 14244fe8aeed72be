"""The delivery tasks: ``encode`` (one chunk of a movie) and ``deliver`` (join + verify, or an image sequence).

Planned by ``jobs.deliver``; the work is ``delivery``'s (PyAV, the one
linear → display conversion, the atomic writer), this module only maps a
task onto it. ``task.params``: ``deliverable`` (a ``delivery.MovieDeliverable``
or ``SequenceDeliverable``), ``views`` (the views of each frame it takes, in
``task.inputs`` order frame by frame), ``frames`` (the job's frame numbers).

- ``encode``: ``task.inputs`` are the chunk's frames, ``task.outputs[0]`` the
  chunk file; ``params["first"]`` its position in the movie.
- ``deliver`` of a movie: ``task.inputs`` are the chunk files, then every
  frame (for verification), then the audio track when there is one; the
  joined movie is verified (frame count and duration, PSNR every Nth frame,
  codec, size, pixel format, colour tags) under a temporary name and takes
  its name only when it passes (a failure raises and leaves no file there).
- ``deliver`` of a sequence: ``task.inputs`` are the frames; the show folder
  is written beside, read back and compared exactly, then put in place.

The returned metadata (journaled with the task's Done) carries the
verification report.
"""
from __future__ import annotations

import contextlib
import os
from typing import Sequence

from ..errors import DeliverableError, TaskInputError
from .paths import input_path, output_path

__all__ = ["run_encode", "run_deliver"]


def _sources(task, root: str, paths: Sequence[str]) -> list:
    """Frame sources as ``delivery`` takes them: a path per frame, or a tuple of paths (one per view)."""
    views = tuple(task.params.get("views") or ("main",))
    full = [input_path(root, p) for p in paths]
    if len(full) % len(views):
        raise TaskInputError("<inputs>", f"{len(full)} frame files are not a whole number of frames of views {views}")
    missing = [p for p in full if not os.path.exists(p)]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise TaskInputError(missing[0], f"frame is missing{more}")
    if len(views) == 1:
        return full
    return [tuple(full[i:i + len(views)]) for i in range(0, len(full), len(views))]


def _threads(movie) -> int:
    """The encoder's threads: the deliverable's, else the farm's share of the machine for this worker."""
    from ..cluster import THREADS_ENV

    if movie.threads:
        return movie.threads
    share = os.environ.get(THREADS_ENV)
    return int(share) if share and share.isdigit() else 0


@contextlib.contextmanager
def _as_farm_errors(name: str, out: str):
    """The delivery library's errors as the farm's: bad inputs and settings are input errors (never retried);
    an encode or a verification that failed is a deliverable that was not made (``out``: what it would be)."""
    from delivery.errors import DeliveryInputError, DeliverySpecError, EncodeError, VerificationError

    try:
        yield
    except VerificationError as exc:
        raise DeliverableError(out, "failed verification, not delivered: " + "; ".join(exc.problems)) from None
    except DeliveryInputError as exc:
        raise TaskInputError(exc.path, exc.message) from None
    except DeliverySpecError as exc:
        raise TaskInputError(f"<deliverable {name}>.{exc.field}", exc.message) from None
    except EncodeError as exc:
        raise DeliverableError(exc.path, exc.message) from None


def run_encode(task, root: str) -> dict:
    """Encode one chunk of a movie (see the module docstring)."""
    from delivery import encode_chunk

    movie = task.params["deliverable"]
    frames = tuple(task.params.get("frames") or ())
    sources = _sources(task, root, task.inputs)
    out = output_path(root, task.outputs[0])
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with _as_farm_errors(movie.name, out):
        result = encode_chunk(sources, out, movie, frames[0] if frames else 0, threads=_threads(movie))
    return {"deliverable": movie.name, "frames": result.frames, "first": task.params.get("first", 0)}


def run_deliver(task, root: str) -> dict:
    """Join and verify a movie, or write and verify an image sequence (see the module docstring)."""
    d = task.params["deliverable"]
    if task.params.get("kind", "movie") == "movie":
        return _movie(task, root, d)
    return _sequence(task, root, d)


def _movie(task, root: str, movie) -> dict:
    from delivery import join_chunks

    chunks = int(task.params.get("chunks") or 0)
    audio = movie.audio
    frame_inputs = task.inputs[chunks:len(task.inputs) - (1 if audio else 0)]
    chunk_paths = [input_path(root, p) for p in task.inputs[:chunks]]
    missing = [p for p in chunk_paths if not os.path.exists(p)]
    if missing:
        raise TaskInputError(missing[0], "encoded chunk is missing")
    sources = _sources(task, root, frame_inputs)
    out = output_path(root, task.outputs[0])
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with _as_farm_errors(movie.name, out):
        result = join_chunks(chunk_paths, out, movie, audio, verify=sources)
    meta = {"deliverable": movie.name, "kind": "movie", "codec": movie.codec, "frames": result.frames,
            "seconds": float(result.duration)}
    if result.warnings:
        meta["warnings"] = list(result.warnings)
    if result.report is not None:
        meta["verify"] = result.report.to_json()
    return meta


def _sequence(task, root: str, seq) -> dict:
    from delivery import write_sequence

    sources = _sources(task, root, task.inputs)
    frames = tuple(task.params.get("frames") or ())
    folder_parent = os.path.dirname(os.path.dirname(output_path(root, task.outputs[0])))
    with _as_farm_errors(seq.name, os.path.join(folder_parent, seq.name)):
        result = write_sequence(sources, folder_parent, seq, frames)
    written = {os.path.realpath(p) for p in result.files}
    planned = {output_path(root, o) for o in task.outputs}
    if written != planned:
        raise DeliverableError(result.folder, f"wrote {len(written)} files, the plan names {len(planned)}")
    return {"deliverable": seq.name, "kind": "sequence", "files": len(result.files), "verify": {"ok": True}}
