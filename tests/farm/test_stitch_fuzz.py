"""``farm stitch --sidecar`` on malformed and mutated views sidecars: a clear error or a good run, never a traceback.

The sidecars are real ones, written by the ``tgs_interp`` command (``-s``), with and
without widened eyes; the rendered eyes beside them are real EXR files. The fuzz
mutates the JSON (fields set to wrong types and absurd numbers, keys and images
removed or repeated) and the bytes (truncation, bad UTF-8, huge numbers, deep
nesting) with a fixed seed, and runs the command on a real LocalCluster.
"""
from __future__ import annotations

import copy
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from farm.cli import cli
from farm.errors import TaskInputError
from farm.stitch import plan_stereo_sidecar, read_views_sidecar
from projections import read_image, write_image

SCRIPT = b'InitAnim "flight", 1\r\nCamPos 10 20 5\r\nCamH 90\r\nZoom 1\r\nFRend\r\nCamPos 30 20 5\r\nFRend\r\n'
#: The fuzz's size and seed (FUZZ_CASES=2000 FUZZ_SEED=1 for a longer, other search).
CASES = int(os.environ.get("FUZZ_CASES", "160"))
SEED = int(os.environ.get("FUZZ_SEED", "20261215"))


def _tgs_interp(*args: str) -> None:
    subprocess.run([str(Path(sys.executable).parent / "tgs_interp"), *args], check=True, capture_output=True)


@pytest.fixture(scope="module")
def sidecars(tmp_path_factory) -> dict[str, Path]:
    """Real sidecars by tgs_interp -s, and the eyes they name, rendered (random pixels) beside them."""
    d = tmp_path_factory.mktemp("sidecars")
    (d / "flight.tgs").write_bytes(SCRIPT)
    _tgs_interp("-s", "1", "-n", "1", "-f", "2", "--width", "40", "--zero-parallax", "10", "-o", str(d / "wide"),
                str(d / "flight.tgs"))
    _tgs_interp("-s", "0.5", "-n", "0", "-o", str(d / "plain"), str(d / "flight.tgs"))
    rng = np.random.default_rng(7)
    out = {}
    for name in ("wide", "plain"):
        side = d / name / "flight.views.json"
        for im in json.loads(side.read_text())["images"]:
            width = im["render_width"] or 24
            write_image(d / name / (im["image"] + ".exr"), rng.random((6, width, 3), dtype=np.float32))
        out[name] = side
    return out


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        yield lc.scheduler_address


def _stitch(sidecar: Path, images: Path, out: Path, scheduler: str):
    args = ["stitch", "--stereo", "--sidecar", str(sidecar), "--images", str(images), "--out",
            str(out / "p.%04d.{eye}.exr"), "--scheduler", scheduler, "--no-progress"]
    return CliRunner().invoke(cli, args, catch_exceptions=True)


# --- each malformed field, by hand ----------------------------------------------------------------

def _edit(entry: int, **fields):
    def apply(doc):
        for k, v in fields.items():
            if v is _DROP:
                del doc["images"][entry][k]
            else:
                doc["images"][entry][k] = v
        return doc
    return apply


_DROP = object()

MALFORMED = [
    (_edit(0, crop=8), "images[0].crop: expected [left, right] whole numbers of pixels (0 to 65,536) or null, got 8"),
    (_edit(0, crop=["x", 0]), 'images[0].crop: expected [left, right] whole numbers of pixels (0 to 65,536) or null, '
                              'got ["x", 0]'),
    (_edit(1, crop=[0, -2]), "images[1].crop: expected"),
    (_edit(0, crop=[2, 0, 0]), "images[0].crop: expected"),
    (_edit(0, final_width=float("nan")), "images[0].final_width: expected a whole number of pixels or null "
                                         "(1 to 65,536), got NaN"),
    (_edit(0, final_width=1e308), "images[0].final_width: expected a whole number of pixels or null (1 to 65,536), "
                                  "got 1e+308"),
    (_edit(0, final_width=True), "images[0].final_width: expected"),
    (_edit(0, image=None), "images[0].image: expected the image's file name without extension, got null"),
    (_edit(0, image=""), "images[0].image: expected"),
    (_edit(0, image=["x"]), "images[0].image: expected"),
    (_edit(2, frame="1"), 'images[2].frame: expected a whole frame number (-1,000,000,000 to 1,000,000,000), got "1"'),
    (_edit(2, frame=10**30), "images[2].frame: expected a whole frame number (-1,000,000,000 to 1,000,000,000), "
                             "got 1000000000000000000000000000000"),
    (_edit(2, frame=2.0), "images[2].frame: expected"),
    (_edit(0, view=7), "images[0].view: expected a view name (L, R, a face letter) or null, got 7"),
    (_edit(0, frame=_DROP), "images[0]: missing frame"),
    (_edit(3, image=_DROP, view=_DROP), "images[3]: missing image, view"),
    (_edit(0, render_width=99), "images[0]: render_width 99 is not final_width 40 + crop [2, 0]"),
    (_edit(0, render_width=0), "images[0].render_width: expected"),
    (lambda doc: {**doc, "images": doc["images"] + [doc["images"][0]]}, "images[6]: frame 1 view L again "
                                                                        "(first at images[0])"),
    (lambda doc: {k: v for k, v in doc.items() if k != "images"}, "images: missing (expected the list of "
                                                                  "rendered images)"),
    (lambda doc: {**doc, "images": {"0": 1}}, 'images: expected a list of images, got {"0": 1}'),
    (lambda doc: {**doc, "images": [5] + doc["images"]}, "images[0]: expected an object with image, frame and "
                                                         "view, got 5"),
    (lambda doc: doc["images"], "expected a JSON object (a tgs_interp views sidecar), got list"),
    (_edit(0, crop=8, final_width="40"), "2 problems: images[0].crop: expected"),
]


@pytest.mark.parametrize("mutate, message", MALFORMED, ids=[m for _, m in MALFORMED])
def test_each_malformed_field_is_named(sidecars, tmp_path, mutate, message):
    doc = mutate(json.loads(sidecars["wide"].read_text()))
    side = sidecars["wide"].parent / f"case-{abs(hash(message))}.views.json"
    side.write_text(json.dumps(doc, allow_nan=True))
    with pytest.raises(TaskInputError) as info:
        read_views_sidecar(side)
    assert info.value.path == str(side)
    assert message in info.value.message
    assert not info.value.retryable


BAD_BYTES = [
    (b'{"images": [', "is not JSON (Expecting value at line 1 column 13)"),
    (b"", "is not JSON (Expecting value at line 1 column 1)"),
    (b'{"images": []} trailing', "is not JSON (Extra data at line 1 column 16)"),
    (b'{"images": [\xff]}', "is not UTF-8 text (byte 12)"),
    ('\ufeff{"images": []}'.encode(), "is not JSON (Unexpected UTF-8 BOM"),
    (b'{"images": [{"frame": ' + b"9" * 5000 + b"}]}", "is not a views sidecar: Exceeds the limit (4300 digits)"),
    (b'{"images": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", "is nested too deeply"),
    (b'{"images": [], "images": []}', "is not a views sidecar: the key 'images' appears twice in one object"),
    (b'{"images": []}', "names no stereo (L/R) images"),
]


@pytest.mark.parametrize("data, message", BAD_BYTES, ids=[m for _, m in BAD_BYTES])
def test_a_file_that_is_not_a_sidecar_is_named(tmp_path, data, message):
    side = tmp_path / "x.views.json"
    side.write_bytes(data)
    with pytest.raises(TaskInputError) as info:
        plan_stereo_sidecar(str(side), str(tmp_path / "o.%04d.{eye}.exr"))
    assert info.value.path == str(side) and message in info.value.message, info.value.message


def test_a_directory_or_an_unreadable_sidecar_is_named(tmp_path):
    with pytest.raises(TaskInputError, match="is a directory"):
        read_views_sidecar(tmp_path)
    side = tmp_path / "x.views.json"
    side.write_text("{}")
    side.chmod(0)
    if os.access(side, os.R_OK):  # root reads anything: make the file too big to read instead
        side.chmod(0o644)
        with open(side, "wb") as fh:
            fh.truncate((64 << 20) + 1)
        with pytest.raises(TaskInputError, match="more than a views sidecar may be"):
            read_views_sidecar(side)
    else:
        with pytest.raises(TaskInputError, match="cannot be read"):
            read_views_sidecar(side)


def test_the_issues_examples_through_the_command(sidecars, tmp_path, scheduler):
    for mutate, message in MALFORMED[:2] + MALFORMED[4:5] + MALFORMED[7:8]:
        side = tmp_path / "s.views.json"
        side.write_text(json.dumps(mutate(json.loads(sidecars["wide"].read_text())), allow_nan=True))
        r = _stitch(side, sidecars["wide"].parent, tmp_path / "out", scheduler)
        assert r.exit_code == 2 and f"error: {side}: {message}" in r.output and "Traceback" not in r.output, r.output
        assert not (tmp_path / "out").exists()
    # the real sidecar as written runs
    r = _stitch(sidecars["wide"], sidecars["wide"].parent, tmp_path / "out", scheduler)
    assert r.exit_code == 0, r.output
    assert read_image(tmp_path / "out/p.0001.L.exr").pixels.shape == (6, 40, 3)


# --- the seeded fuzz ------------------------------------------------------------------------------

NASTY = [8, -1, 0, 1, 2, 40, 2**31, 2**63, 10**30, 1e308, float("nan"), float("inf"), -0.0, 1.5, True, False, None,
         "", "8", "L", "R", "f", "x", "../../etc/passwd", "/abs/name", "a" * 5000, "\u0000", "é", [], [0], ["x", 0],
         [0, 0], [2, 0], [0, 2], [8, 0], [-1, 0], [1, 2, 3], [None, None], [1.0, 0], {}, {"a": 1}, [[0, 0]]]
KEYS = ["image", "frame", "view", "crop", "final_width", "render_width", "script", "camera", "script_frame",
        "zero_parallax_tu", "extra"]
NUMBERS = ["1e999", "NaN", "-Infinity", "9" * 5000, "1" * 400, "-0", "1.0", "1e-400", "2e9"]


def _mutate_doc(rng: random.Random, doc) -> tuple[object, str]:
    op = rng.choice(["set", "set", "set", "delete", "drop", "dup", "swap", "refame", "top"])
    images = doc.get("images") if isinstance(doc, dict) else None
    if not isinstance(images, list) or not images or op == "top":
        if rng.random() < 0.5 and isinstance(doc, dict):
            doc["images"] = copy.deepcopy(rng.choice(NASTY))
            return doc, "images = nasty"
        return copy.deepcopy(rng.choice(NASTY)), "document = nasty"
    i = rng.randrange(len(images))
    entry = images[i]
    if not isinstance(entry, dict):
        images[i] = copy.deepcopy(rng.choice(NASTY))
        return doc, f"images[{i}] = nasty"
    if op == "set":
        key, value = rng.choice(KEYS), copy.deepcopy(rng.choice(NASTY))
        entry[key] = value
        return doc, f"images[{i}].{key} = {value!r:.40}"
    if op == "delete" and entry:
        key = rng.choice(sorted(entry))
        del entry[key]
        return doc, f"del images[{i}].{key}"
    if op == "drop":
        del images[i]
        return doc, f"del images[{i}]"
    if op == "dup":
        images.insert(rng.randrange(len(images) + 1), copy.deepcopy(entry))
        return doc, f"dup images[{i}]"
    if op == "swap":
        entry["view"] = {"L": "R", "R": "L"}.get(entry.get("view"), "L")
        return doc, f"swap images[{i}].view"
    entry["frame"] = rng.choice([-5, 0, 2, 3, 10**9, -(10**9), 10**9 + 1])
    return doc, f"images[{i}].frame = {entry['frame']}"


def _mutate_bytes(rng: random.Random, data: bytes) -> tuple[bytes, str]:
    op = rng.choice(["truncate", "flip", "insert", "number", "bom", "nest", "dupkey"])
    if not data:
        return b"{", "empty, then {"
    if op == "truncate":
        n = rng.randrange(len(data))
        return data[:n], f"truncate at {n}"
    if op == "flip":
        n = rng.randrange(len(data))
        return data[:n] + bytes([data[n] ^ (1 << rng.randrange(8))]) + data[n + 1:], f"flip byte {n}"
    if op == "insert":
        n = rng.randrange(len(data))
        junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 4)))
        return data[:n] + junk + data[n:], f"insert {junk!r} at {n}"
    if op == "number":
        spots = [m for m in range(len(data)) if data[m:m + 1].isdigit() and not data[m - 1:m].isdigit()]
        n = rng.choice(spots) if spots else len(data)
        end = n
        while end < len(data) and data[end:end + 1] in b"0123456789.eE+-":
            end += 1
        number = rng.choice(NUMBERS).encode()
        return data[:n] + number + data[end:], f"number at {n} = {number[:20]!r}"
    if op == "bom":
        return b"\xef\xbb\xbf" + data, "BOM"
    if op == "nest":
        depth = rng.choice([50, 5000, 200_000])
        return data.replace(b'"crop":', b'"crop": ' + b"[" * depth + b"]" * depth + b', "x":', 1), f"nest {depth}"
    return data.replace(b'"final_width":', b'"final_width": 1, "final_width":', 1), "duplicate key"


def test_fuzzed_sidecars_exit_0_or_2_never_a_traceback(sidecars, tmp_path, scheduler):
    rng = random.Random(SEED)
    problems, outcomes = [], {0: 0, 2: 0}
    for case in range(CASES):
        name = rng.choice(sorted(sidecars))
        data = sidecars[name].read_bytes()
        steps = []
        for _ in range(rng.randint(1, 3)):
            if rng.random() < 0.7:
                try:
                    doc = json.loads(data)
                except (ValueError, RecursionError):
                    break  # an earlier byte mutation broke the JSON: that is the case
                doc, step = _mutate_doc(rng, doc)
                data = json.dumps(doc, allow_nan=True).encode()
            else:
                data, step = _mutate_bytes(rng, data)
            steps.append(step)
        side = tmp_path / f"case{case:04d}.views.json"
        side.write_bytes(data)
        out = tmp_path / f"out{case:04d}"
        r = _stitch(side, sidecars[name].parent, out, scheduler)
        crashed = r.exception is not None and not isinstance(r.exception, SystemExit)
        if crashed or r.exit_code not in (0, 2) or "Traceback" in r.output:
            problems.append(f"case {case} ({name}: {'; '.join(steps)}): exit {r.exit_code} {r.exception!r}\n"
                            f"{r.output[-600:]}")
            continue
        outcomes[r.exit_code] += 1
        if r.exit_code == 2:
            # the message names the sidecar or the image it could not use, and nothing was written
            if not (str(side) in r.output or str(sidecars[name].parent) in r.output) or out.exists():
                problems.append(f"case {case} ({'; '.join(steps)}): exit 2 without naming the file: {r.output}")
        elif not list(out.glob("p.*.L.exr")):
            problems.append(f"case {case} ({'; '.join(steps)}): exit 0 but no pair written: {r.output}")
    print(f"{CASES} fuzzed sidecars: {outcomes[0]} ran, {outcomes[2]} refused with a message")
    assert not problems, f"{len(problems)} of {CASES} cases:\n" + "\n".join(problems[:10])
    assert outcomes[0] > CASES // 20 and outcomes[2] > CASES // 2, outcomes  # the fuzz reaches both ends
