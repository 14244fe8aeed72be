"""Fuzzing ``farm validate`` with mutated example specs: never a traceback, exit 0 or 2, quickly.

The mutations are seeded (the same inputs every run): byte flips, truncation, duplicated,
dropped and swapped lines, random unicode (control characters, byte-order marks, surrogate
bytes), and YAML-shaped damage (a scalar replaced by a list, mapping, alias, huge number or
deep nesting). Every shipped example is a seed, so a new example is fuzzed too.
"""
from __future__ import annotations

import copy
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings, strategies as st

from farm.cli import cli
from farm.renderers import RENDERERS
from jobs import SpecValidationError, parse_spec

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SEEDS = sorted(EXAMPLES.glob("*.yaml"))

_JUNK = ["\x00", "\x07", "\x1b", "\ufeff", "\u202e", "\U0001f600", "\ud800".encode("utf-8", "surrogatepass").decode("latin-1"),
         "é", "\t", "\r", "\n", ":", "- ", "&a ", "*a", "!!python/object:os.system ", "{", "[", "]", "}", "? ", "'", '"',
         "%YAML 1.1\n", "---\n", "...\n", "<<: ", "~", ".nan", "-.inf", "1e999", "0x7f", "!!binary ", "|\n", ">\n"]
_VALUES = ["[a]", "{a: 1}", "[builtin, png]", "*x", "&x {a: [1, 2]}", "1000000000", "-1000000000", "1e308", "0",
           "-3", "null", "''", "[" * 200 + "]" * 200, "0-1000000000", "true", "2020-13-45", "!!timestamp 2001-01-01",
           "9" * 4400, "[1, 2, 3]", "{engine: [x]}"]


def mutate(data: bytes, rng: random.Random) -> bytes:
    """One to three random edits of ``data``."""
    for _ in range(rng.randint(1, 3)):
        kind = rng.randrange(8)
        lines = data.split(b"\n")
        if kind == 0 and data:  # flip a byte
            i = rng.randrange(len(data))
            data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]
        elif kind == 1:  # truncate
            data = data[: rng.randrange(len(data) + 1)]
        elif kind == 2 and lines:  # duplicate a line
            i = rng.randrange(len(lines))
            data = b"\n".join(lines[: i + 1] + lines[i:])
        elif kind == 3 and len(lines) > 1:  # drop or swap lines
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
            if rng.random() < 0.5:
                del lines[i]
            data = b"\n".join(lines)
        elif kind == 4:  # insert junk text
            i = rng.randrange(len(data) + 1)
            data = data[:i] + rng.choice(_JUNK).encode("utf-8", "surrogatepass") + data[i:]
        elif kind == 5:  # random unicode run
            i = rng.randrange(len(data) + 1)
            text = "".join(chr(rng.choice([rng.randrange(32), rng.randrange(0x20, 0x3000), rng.randrange(0x10000, 0x10FFFF)]))
                           for _ in range(rng.randint(1, 8)))
            data = data[:i] + text.encode("utf-8", "surrogatepass") + data[i:]
        elif kind == 6 and lines:  # replace a value with a YAML-shaped surprise
            i = rng.randrange(len(lines))
            if b":" in lines[i]:
                key = lines[i].split(b":", 1)[0]
                lines[i] = key + b": " + rng.choice(_VALUES).encode()
                data = b"\n".join(lines)
        elif kind == 7:  # an encoding the loader must name
            data = rng.choice([b"\xff\xfe", b"\xfe\xff", b"\xef\xbb\xbf", b""]) + data.decode("utf-8", "replace").encode(
                rng.choice(["utf-16-le", "utf-16-be", "latin-1", "utf-8"]), "replace")
    return data


def _cases(n: int, seed: int) -> list[tuple[str, bytes]]:
    rng = random.Random(seed)
    out = []
    for k in range(n):
        src = rng.choice(SEEDS)
        out.append((f"{src.stem}-{k}", mutate(src.read_bytes(), rng)))
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    # The examples beside their .tgs script, so that relative paths in the mutants still resolve.
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(EXAMPLES, root / "examples")
    return root / "examples"


def test_validate_never_crashes_on_mutated_examples(workdir):
    runner = CliRunner()
    worst, exits = 0.0, {0: 0, 2: 0}
    path = workdir / "mutant.yaml"
    for name, data in _cases(400, seed=12):
        path.write_bytes(data)
        start = time.perf_counter()
        result = runner.invoke(cli, ["validate", str(path)])
        took = time.perf_counter() - start
        worst = max(worst, took)
        assert result.exit_code in (0, 2), f"{name}: exit {result.exit_code}\n{result.output}"
        if result.exception is not None:
            assert isinstance(result.exception, SystemExit), f"{name}: {result.exception!r}\n{data[:300]!r}"
        assert "Traceback" not in result.output, f"{name}:\n{result.output}"
        assert took < 3.0, f"{name}: validate took {took:.1f} s"
        exits[result.exit_code] += 1
        if result.exit_code == 2:
            assert "problem" in result.output or result.output.startswith("error: "), f"{name}:\n{result.output}"
    assert exits[2] > 100 and exits[0] > 5  # the mutants hit both sides (a fuzz that never passes tests nothing)


_RETYPED = [None, 0, -1, 1, 10**9, -10**9, 10**30, 1.5, 1e308, float("inf"), float("nan"), "", "x", "0-3", [], [1], ["a"],
            {}, {"a": 1}, [[1, 2, 3]], True, {"fbm": {}}, "builtin", "png", [1, 2, 3], {"hold": True}]


def _retype(doc, rng: random.Random):
    """Replace one to three values anywhere in the parsed spec by a value of another type or size."""
    for _ in range(rng.randint(1, 3)):
        spots = []

        def walk(node, path):
            spots.append(path)
            items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
            for k, v in items:
                walk(v, path + (k,))

        walk(doc, ())
        path = rng.choice(spots)
        value = copy.deepcopy(rng.choice(_RETYPED))
        if not path:
            doc = value
            continue
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        parent[path[-1]] = value
    return doc


def test_validate_and_plan_never_crash_on_retyped_values(workdir):
    # Type confusion deeper than byte damage reaches: every field gets lists, mappings, huge and
    # non-finite numbers; what validate accepts must also plan.
    runner = CliRunner()
    rng = random.Random(3)
    path = workdir / "retyped.yaml"
    exits = {0: 0, 2: 0}
    for k in range(250):
        src = rng.choice(SEEDS)
        path.write_text(yaml.safe_dump(_retype(yaml.safe_load(src.read_text()), rng)))
        for args in (["validate", str(path)], ["plan", "--json", str(path)]):
            result = runner.invoke(cli, args)
            assert result.exit_code in (0, 2), f"{src.stem}-{k} {args[0]}: {result.exception!r}\n{path.read_text()[:400]}"
            assert result.exception is None or isinstance(result.exception, SystemExit), \
                f"{src.stem}-{k} {args[0]}: {result.exception!r}"
            if args[0] == "validate":
                exits[result.exit_code] += 1
                if result.exit_code:
                    break
            else:
                assert result.exit_code == 0, f"validate accepted what plan refused:\n{result.output[:400]}"
    assert exits[0] > 10 and exits[2] > 100


_SCRIPT_LINES = [b"CamPos 1e308, 0, 0", b'InitAnim "x", 100000000000000000', b"CamH nan", b"Zoom 0", b"Zoom -1",
                 b"CamP 1e300", b"FRend\n" * 50, b"InitAnim", b"CamPos", b"\xff\xfe"]


@pytest.mark.filterwarnings("ignore::UserWarning")  # the mutants' script warnings (tgs.TgsWarning)
def test_validate_and_plan_never_crash_on_a_mutated_camera_script(workdir, tmp_path):
    # The spec reads its .tgs while validating: the script's damage must come back as a problem too.
    runner = CliRunner()
    rng = random.Random(5)
    script = (EXAMPLES / "flyover.tgs").read_bytes()
    spec = tmp_path / "panorama.yaml"
    spec.write_text((EXAMPLES / "panorama.yaml").read_text().replace("tgs: flyover.tgs", "tgs: fly.tgs"))
    for k in range(120):
        data = mutate(script, rng)
        if rng.random() < 0.5:
            lines = data.split(b"\n")
            lines.insert(rng.randrange(len(lines) + 1), rng.choice(_SCRIPT_LINES))
            data = b"\n".join(lines)
        (tmp_path / "fly.tgs").write_bytes(data)
        for args in (["validate", str(spec)], ["plan", "--json", str(spec)]):
            result = runner.invoke(cli, args)
            assert result.exit_code in (0, 2) and (result.exception is None or isinstance(result.exception, SystemExit)), \
                f"script {k} {args[0]}: {result.exception!r}\n{data[:300]!r}"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])  # time: asserted above
@given(st.one_of(st.binary(max_size=400), st.text(st.characters(blacklist_categories=()), max_size=400),
                 st.sampled_from([p.read_text() for p in SEEDS]).flatmap(
                     lambda t: st.integers(0, len(t)).flatmap(lambda i: st.text(max_size=20).map(lambda x: t[:i] + x + t[i:])))))
def test_parse_spec_raises_only_spec_errors(data):
    from jobs.yamlsource import decode_spec_bytes

    text = data if isinstance(data, str) else None
    try:
        if text is None:
            text = decode_spec_bytes(data, "fuzz.yaml")
        parse_spec(text, str(EXAMPLES / "fuzz.yaml"), RENDERERS)
    except SpecValidationError as exc:
        assert exc.problems and all(p.message for p in exc.problems)


@pytest.mark.parametrize("name,text", [
    ("bomb", "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n"
                                                              for p, c in zip("abcdefgh", "bcdefghi"))),
    ("engine-list", (EXAMPLES / "flight.yaml").read_text().replace("engine: builtin", "engine: [builtin]")),
])
def test_the_real_command_exits_2_without_a_traceback(tmp_path, name, text):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", "from farm.cli import main; main()", "validate", str(path)],
                          capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "problem in" in proc.stderr
    assert time.perf_counter() - start < 30
