"""Image sequences in fulldome show-file form: a folder per show of numbered, square 8/16-bit PNG or TIFF masters.

The show's folder is built under a temporary name beside its final one, every file read back and
compared with its source picture (exactly: the code values are the ones written), and only then
renamed into place; a show that was there before is replaced whole, never left half old, half new.

Example
-------
>>> SequenceDeliverable(name="aurora").filename(7)
'aurora_00007.png'
"""
from __future__ import annotations

import os
import secrets
import shutil
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from projections.files import TEMP_MARK

from .colour import picture, resize
from .errors import DeliveryInputError, VerificationError
from .spec import SequenceDeliverable

__all__ = ["write_sequence", "verify_sequence", "SequenceResult"]


@dataclass(frozen=True)
class SequenceResult:
    folder: str
    files: tuple[str, ...]


def _pictures(frame_paths: Sequence, seq: SequenceDeliverable):
    first = size = None
    for sources in frame_paths:
        codes = picture(sources, transfer="srgb", bits=seq.bits, stereo=seq.stereo)
        packed = (codes.shape[1], codes.shape[0])
        if first is None:
            first = packed
            view = (packed[0] // (2 if seq.stereo == "side_by_side" else 1),
                    packed[1] // (2 if seq.stereo == "top_bottom" else 1))
            problems = seq.size_problems(*view)
            if problems:
                raise DeliveryInputError(_first(sources), problems[0][1])
            size = seq.output_size(*view)
        elif packed != first:
            raise DeliveryInputError(_first(sources), f"is {packed[0]}×{packed[1]}, the sequence's first frame "
                                                      f"{first[0]}×{first[1]}")
        yield codes if size == packed else resize(codes, *size)


def _first(sources) -> str:
    return os.fspath(sources if isinstance(sources, (str, os.PathLike)) else sources[0])


def _numbers(seq: SequenceDeliverable, count: int, frame_numbers: Sequence[int] | None) -> list[int]:
    if seq.number_from == "frame":
        if frame_numbers is None or len(frame_numbers) != count:
            raise DeliveryInputError("frames", "number_from: frame needs the job's frame number of every image")
        return [int(n) for n in frame_numbers]
    return list(range(count))


def write_sequence(frame_paths: Sequence, root: str | os.PathLike, seq: SequenceDeliverable,
                   frame_numbers: Sequence[int] | None = None) -> SequenceResult:
    """Write the show folder ``root/<seq.name>`` from ``frame_paths`` (each a path, or one per view), verified.

    Raises ``VerificationError`` (and leaves any earlier folder as it was) when a file read back differs.
    """
    from projections.imageio import write_image

    problems = seq.validate()
    if problems:
        from .errors import DeliverySpecError

        raise DeliverySpecError(*problems[0])
    root = os.fspath(root)
    final = os.path.join(root, seq.name)
    numbers = _numbers(seq, len(frame_paths), frame_numbers)
    inside = [p for p in _flat(frame_paths) if _within(p, final)]
    if inside:  # the folder is replaced whole: its own files cannot be the show's sources
        raise DeliveryInputError(inside[0], f"is inside the show folder {final} that this sequence replaces")
    os.makedirs(root, exist_ok=True)
    work = os.path.join(root, f".{seq.name}{TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}")
    os.makedirs(work)
    try:
        names = []
        for number, codes in zip(numbers, _pictures(frame_paths, seq)):
            name = seq.filename(number)
            write_image(os.path.join(work, name), codes, ("R", "G", "B"), bits=seq.bits)
            names.append(name)
        report = verify_sequence(work, frame_paths, seq, frame_numbers)
        if report:
            raise VerificationError(final, report)
        _replace_folder(work, final)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return SequenceResult(final, tuple(os.path.join(final, n) for n in names))


def _flat(frame_paths: Sequence) -> list[str]:
    return [os.fspath(p) for sources in frame_paths
            for p in ([sources] if isinstance(sources, (str, os.PathLike)) else sources)]


def _within(path: str, folder: str) -> bool:
    path, folder = os.path.realpath(path), os.path.realpath(folder)
    return os.path.commonpath([path, folder]) == folder


def _replace_folder(new: str, final: str) -> None:
    """Put folder ``new`` at ``final``; an old ``final`` is moved aside first and removed after."""
    old = None
    if os.path.exists(final):
        old = f"{final}{TEMP_MARK}old-{secrets.token_hex(4)}"
        os.replace(final, old)
    try:
        os.replace(new, final)
    except BaseException:
        if old is not None:
            os.replace(old, final)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def verify_sequence(folder: str | os.PathLike, frame_paths: Sequence, seq: SequenceDeliverable,
                    frame_numbers: Sequence[int] | None = None) -> list[str]:
    """Problems of a written show folder: a file missing, extra, of the wrong size or depth, or not exactly its source."""
    from projections.errors import ImageIOError
    from projections.imageio import image_format, read_image

    folder = os.fspath(folder)
    numbers = _numbers(seq, len(frame_paths), frame_numbers)
    want = [seq.filename(n) for n in numbers]
    problems = []
    present = set(os.listdir(folder)) if os.path.isdir(folder) else set()
    missing = [n for n in want if n not in present]
    if missing:
        problems.append(f"{len(missing)} of {len(want)} files missing (first: {missing[0]})")
    extra = sorted(present - set(want))
    if extra:
        problems.append(f"{len(extra)} files that are not the show's frames (first: {extra[0]})")
    dtype = np.uint8 if seq.bits == 8 else np.uint16
    for name, source in zip(want, _pictures(frame_paths, seq)):
        if name in missing:
            continue
        try:
            stored = image_format(os.path.join(folder, name))
            got = read_image(os.path.join(folder, name), dtype=dtype).pixels
        except ImageIOError as exc:
            problems.append(f"{name}: {exc.message}")
            continue
        if stored != np.dtype(dtype).name or got.shape != source.shape:
            problems.append(f"{name} is {got.shape[1]}×{got.shape[0]}×{got.shape[2]} {stored}, expected "
                            f"{source.shape[1]}×{source.shape[0]}×3 {np.dtype(dtype).name}")
        elif not np.array_equal(got, source):
            problems.append(f"{name} differs from its source frame")
    return problems
