"""Seeded fuzz of stroke files (SVG and YAML) through ``farm terrain sketch``: never a traceback.

Each case mutates a valid stroke file (extreme or malformed numbers, transforms,
sizes, nesting, aliases, bytes that are not UTF-8, truncation) and runs the real
command in-process. Every run must end with exit 0 (a terrain written, all
heights finite) or exit 2 (an ``error:`` line, nothing written) — never an
uncaught exception, and never a run that takes seconds.
"""
from __future__ import annotations

import random
import re
import time

import numpy as np
import pytest
from click.testing import CliRunner

from farm.cli.terrain_sketch import command

CAMERA = "{position: [320, -40, 60], heading: 0, pitch: -8, fov: 60, width: 160, height: 90}"
ARGS = ["--camera", CAMERA, "--size", "65", "--cell", "10"]

SVG_SEEDS = [
    '<svg xmlns="http://www.w3.org/2000/svg" width="160" height="90">'
    '<polyline class="mountain" points="35,60 80,20 120,60"/>'
    '<polyline class="river" data-width="30" data-depth="3" points="20,85 140,80"/></svg>',
    '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 320 180"><g transform="rotate(10 160 90)">'
    '<polygon class="mountain" points="70,120 160,40 240,120"/></g>'
    '<path class="smooth" data-radius="40" d="M 20 170 C 80 150 200 150 300 170"/>'
    '<path data-mode="valley" d="M60,120 Q160,170 260,120"/></svg>',
    '<svg xmlns="http://www.w3.org/2000/svg" width="160" height="90"><g class="river"><g transform="scale(1)">'
    '<line x1="20" y1="85" x2="150" y2="75" stroke="#0000ff"/></g></g>'
    '<path class="mountain" d="M30 60 l20 -30 a 20 20 0 0 1 40 0 l 20 30 z" transform="skewX(10)"/></svg>',
]

YAML_SEEDS = [
    "canvas: [160, 90]\nstrokes:\n  - mode: mountain\n    points: [[35, 60], [80, 20], [120, 60]]\n"
    "  - {mode: river, points: [[20, 85], [140, 80]], width: 30, depth: 3}\n",
    "- {mode: smooth, points: [[20, 80], [140, 80]], radius: 40, strength: 0.5}\n"
    "- {mode: valley, points: [[30, 60], [80, 80], [130, 60]]}\n",
]

EXTREME_NUMBERS = ["1e308", "-1e308", "1e309", "nan", "inf", "-inf", "0", "-0", "1e-320", "1e6", "-1e7",
                   "99999999999999999999999999", "1e", ".", "--1", "0x10", "1e3000", "2147483648"]
TRANSFORMS = ["skewX(90)", "skewY(-90)", "skewX(270)", "rotate(nan)", "scale(0)", "scale(1e308)",
              "scale(1e200) scale(1e200)", "matrix(1 0 0 1 0)", "matrix(1e308 0 0 1e308 0 0)", "translate()",
              "rotate(45 1e308 0)", "bogus(1)", "translate(1e12,1e12)", "scale(-1,1)"]
SIZE_ATTRS = ["data-width", "data-depth", "data-radius", "data-strength", "data-mode"]


def _mutate_svg(text: str, rng: random.Random) -> bytes:
    kind = rng.randrange(10)
    if kind == 0:  # a number replaced by an extreme or malformed one
        nums = list(re.finditer(r"-?\d+(\.\d+)?", text))
        m = rng.choice(nums)
        text = text[:m.start()] + rng.choice(EXTREME_NUMBERS) + text[m.end():]
    elif kind == 1:  # a transform on some element
        text = re.sub(r"<(polyline|polygon|path|line|g)\b", lambda m: f'<{m.group(1)} transform="{rng.choice(TRANSFORMS)}"'
                      if rng.random() < 0.6 else m.group(0), text, count=0)
    elif kind == 2:  # a size attribute with an extreme value
        attr = rng.choice(SIZE_ATTRS)
        value = rng.choice(EXTREME_NUMBERS + ["river", "lava", ""])
        text = re.sub(r"<(polyline|path|line)\b", f'<\\1 {attr}="{value}"', text, count=1)
    elif kind == 3:  # deep nesting
        depth = rng.choice([100, 1000, 5000])
        body = text[text.index(">") + 1:text.rindex("</svg>")]
        text = text[:text.index(">") + 1] + "<g>" * depth + body + "</g>" * depth + "</svg>"
    elif kind == 4:  # truncated
        text = text[:rng.randrange(len(text))]
    elif kind == 5:  # random characters inserted
        for _ in range(rng.randrange(1, 6)):
            k = rng.randrange(len(text))
            text = text[:k] + rng.choice("<>&\"'=;#/\\ \x00\x07é中\ufeff") + text[k:]
    elif kind == 6:  # a scribble of many points
        n = rng.choice([300, 2000])
        pts = " ".join(f"{rng.uniform(-50, 250):.1f},{rng.uniform(-20, 120):.1f}" for _ in range(n))
        text = text.replace("</svg>", f'<polyline class="{rng.choice(["mountain", "river", "smooth", "valley"])}" '
                                      f'points="{pts}"/></svg>')
    elif kind == 7:  # a viewBox or size that makes no sense
        text = re.sub(r'(viewBox|width|height)="[^"]*"', lambda m: f'{m.group(1)}="{rng.choice(EXTREME_NUMBERS)}"',
                      text, count=1)
    elif kind == 8:  # entities
        text = ('<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;">'
                '<!ENTITY ext SYSTEM "file:///etc/passwd">]>' + text.replace('class="', 'class="&b;&ext;', 1))
    else:  # path data broken
        text = re.sub(r'd="[^"]*"', lambda m: f'd="{rng.choice(["M", "L 1 2", "M 0 0 A 1e308 1e308 0 1 1 5 5", "M 0 0 c", "Z", "M nan nan L 1 1", "M0 0" + " h1" * 5000])}"', text)
    data = text.encode("utf-8")
    if rng.random() < 0.05:
        data = b"\xff\xfe" + text.encode("utf-16-le")
    return data


def _mutate_yaml(text: str, rng: random.Random) -> bytes:
    kind = rng.randrange(9)
    if kind == 0:
        nums = list(re.finditer(r"-?\d+(\.\d+)?", text))
        m = rng.choice(nums)
        text = text[:m.start()] + rng.choice(EXTREME_NUMBERS + [".inf", ".nan", "-.inf", "[1, 2]", "{a: 1}", "null", "true"]) + text[m.end():]
    elif kind == 1:  # aliases: a bomb of shared references, or a self-reference
        if rng.random() < 0.5:
            text = "strokes: &s\n  - {mode: mountain, points: *s}\n"
        else:
            layers = "".join(f"  - &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 9))
            text = "strokes:\n  - &l0 [1, 2]\n" + layers + "  - {points: *l8}\n"
    elif kind == 2:  # deep nesting
        depth = rng.choice([50, 500, 5000])
        text = "strokes: " + "[" * depth + "]" * depth + "\n"
    elif kind == 3:  # keys that are lists or mappings, or odd names
        text = text.replace("mode:", rng.choice(["? [mode]\n    :", "[1]:", "{a: 1}:", "1:", "mode_:", "null:"]), 1)
    elif kind == 4:
        text = text[:rng.randrange(len(text))]
    elif kind == 5:
        for _ in range(rng.randrange(1, 6)):
            k = rng.randrange(len(text))
            text = text[:k] + rng.choice("\t\x00\x07\x1b:-[]{}&*!|>'\"%@`é") + text[k:]
    elif kind == 6:  # a scribble
        n = rng.choice([300, 2000])
        pts = ", ".join(f"[{rng.uniform(-50, 250):.1f}, {rng.uniform(-20, 120):.1f}]" for _ in range(n))
        text = f"strokes:\n  - {{mode: {rng.choice(['mountain', 'river', 'smooth', 'valley'])}, points: [{pts}]}}\n"
    elif kind == 7:  # sizes with extreme values
        key = rng.choice(["width", "depth", "radius", "strength", "mode", "canvas"])
        value = rng.choice(EXTREME_NUMBERS + ["[1, 2]", "river", "-5", "1e308"])
        text = f"canvas: [160, 90]\nstrokes:\n  - {{mode: river, points: [[20, 85], [140, 80]], {key}: {value}}}\n"
    else:
        return rng.choice([b"\xff\xfe\x00s\x00t", text.encode("utf-16"), b"strokes: \xc3\x28\n", b"\x00" * 64])
    return text.encode("utf-8")


def _run(tmp_path, name: str, data: bytes):
    src = tmp_path / name
    src.write_bytes(data)
    out = tmp_path / "out.exr"
    if out.exists():
        out.unlink()
    t = time.perf_counter()
    r = CliRunner().invoke(command, [str(src), "-o", str(out), *ARGS])
    return r, out, time.perf_counter() - t


def _check(r, out, seconds, data: bytes):
    from terrain import read_heightfield

    shown = data[:300]
    assert r.exit_code in (0, 2), f"exit {r.exit_code} for {shown!r}: {r.output}\n{r.exception!r}"
    assert "Traceback" not in r.output, f"traceback for {shown!r}: {r.output}"
    if r.exit_code == 0:
        hf = read_heightfield(out)
        assert hf.nodata is None and np.isfinite(hf.heights).all(), f"non-finite heights for {shown!r}"
    else:
        assert "error:" in r.output and not out.exists(), f"{shown!r}: {r.output}"
    assert seconds < 20.0, f"{seconds:.1f} s for {shown!r}"


@pytest.mark.parametrize("seed", range(4))
def test_mutated_svg_stroke_files_never_crash(tmp_path, seed):
    rng = random.Random(1000 + seed)
    for _ in range(40):
        data = _mutate_svg(rng.choice(SVG_SEEDS), rng)
        r, out, seconds = _run(tmp_path, "s.svg", data)
        _check(r, out, seconds, data)


@pytest.mark.parametrize("seed", range(3))
def test_mutated_yaml_stroke_files_never_crash(tmp_path, seed):
    rng = random.Random(2000 + seed)
    for _ in range(40):
        data = _mutate_yaml(rng.choice(YAML_SEEDS), rng)
        r, out, seconds = _run(tmp_path, "s.yaml", data)
        _check(r, out, seconds, data)


def test_the_seeds_themselves_make_terrain(tmp_path):
    for k, text in enumerate(SVG_SEEDS + YAML_SEEDS):
        name = "s.svg" if text.startswith("<") else "s.yaml"
        r, out, seconds = _run(tmp_path, name, text.encode())
        assert r.exit_code == 0, (k, r.output)


def test_mutated_ter_files_get_one_verdict_from_every_reader(tmp_path):
    """Data reader, info and validation read a .ter the same way: all accept it or all refuse it with the same
    TerrainFormatError, in milliseconds, whatever its header claims."""
    import struct

    from terrain import TerrainFormatError, read_heightfield, read_info
    from terrain.formats import probe_heightfield

    rng = random.Random(7)
    vals = np.arange(-30, 33, dtype="<i2").reshape(7, 9)
    good = (b"TERRAGENTERRAIN " + b"SIZE" + struct.pack("<hxx", 6) + b"XPTS" + struct.pack("<Hxx", 9)
            + b"YPTS" + struct.pack("<Hxx", 7) + b"SCAL" + struct.pack("<3f", 30, 30, 30) + b"CRAD"
            + struct.pack("<f", 6370) + b"CRVM" + struct.pack("<I", 0) + b"ALTW" + struct.pack("<hh", 80, 3)
            + vals.tobytes() + b"\0\0" + b"EOF ")
    p = tmp_path / "m.ter"
    for _ in range(300):
        data = bytearray(good)
        kind = rng.randrange(5)
        if kind == 0:  # a random byte in the header
            data[rng.randrange(16, 80)] = rng.randrange(256)
        elif kind == 1:  # truncated
            data = data[:rng.randrange(len(data))]
        elif kind == 2:  # a size claim out of all proportion
            k = rng.choice([20, 28, 36])
            data[k:k + 2] = struct.pack("<H", rng.choice([0, 1, 2, 32767, 32768, 65535]))
        elif kind == 3:  # an odd SCAL
            data[40:52] = struct.pack("<3f", *(rng.choice([0.0, -30.0, 1e30, 3e38, float("nan"), 30.0]) for _ in range(3)))
        else:  # bytes inserted or removed
            k = rng.randrange(16, len(data))
            data = data[:k] + (bytes(rng.randrange(1, 5)) if rng.random() < 0.5 else b"") + data[k + rng.randrange(0, 3):]
        p.write_bytes(bytes(data))
        verdicts = []
        for fn in (read_heightfield, read_info, probe_heightfield):
            t = time.perf_counter()
            try:
                fn(p)
                verdicts.append("ok")
            except TerrainFormatError as exc:
                verdicts.append(exc.message)
            assert time.perf_counter() - t < 1.0
        assert len(set(verdicts)) == 1, (bytes(data[:80]), verdicts)


def test_mutated_heightfield_files_and_sidecars_are_terrain_errors(tmp_path):
    """Every format's reader, info and validation probe, on truncated, bit-flipped and odd-number files and on
    malformed sidecars: a TerrainFormatError or a heightfield, nothing else, and never slowly."""
    import json

    from terrain import Heightfield, TerrainError, read_heightfield, read_info, write_heightfield
    from terrain.formats import probe_heightfield

    rng = random.Random(11)
    z = np.add.outer(np.arange(20.0), np.arange(30.0) * 0.5).astype(np.float32)
    small = Heightfield(z, 30.0, (100.0, 200.0))
    seeds = {}
    for ext in ("asc", "r16", "png", "tif", "exr", "xyz"):
        p = tmp_path / f"seed.{ext}"
        write_heightfield(p, small)
        side = tmp_path / f"seed.{ext}.json"
        seeds[ext] = (p.read_bytes(), side.read_bytes() if side.exists() else None)
    sidecars = [{"shape": [1e308, 2]}, {"shape": "x"}, {"shape": [20]}, {"spacing": "a"}, {"spacing": -1},
                {"origin": [1]}, {"height_min": "a", "height_max": 5}, {"height_min": 9, "height_max": 1},
                {"nodata": 0}, [1, 2], {"shape": [-20, -30]}]
    numbers = ["1e308", "nan", "inf", "-1", "0", "1e400", "99999999999", "2.5"]
    for _ in range(300):
        ext = rng.choice(sorted(seeds))
        data, side = seeds[ext]
        data = bytearray(data)
        kind = rng.randrange(4)
        if kind == 0:
            data = data[:rng.randrange(len(data))]
        elif kind == 1:
            for _ in range(rng.randrange(1, 8)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif kind == 2 and ext in ("asc", "xyz"):
            text = data.decode("latin1")
            m = rng.choice(list(re.finditer(r"-?\d+(\.\d+)?", text)))
            data = bytearray((text[:m.start()] + rng.choice(numbers) + text[m.end():]).encode("latin1"))
        else:
            side = json.dumps(rng.choice(sidecars)).encode()
        p = tmp_path / f"m.{ext}"
        p.write_bytes(bytes(data))
        sp = tmp_path / f"m.{ext}.json"
        if side is not None:
            sp.write_bytes(side)
        elif sp.exists():
            sp.unlink()
        for fn in (read_heightfield, read_info, probe_heightfield):
            t = time.perf_counter()
            try:
                fn(p)
            except TerrainError:
                pass
            assert time.perf_counter() - t < 2.0, (ext, fn.__name__)
