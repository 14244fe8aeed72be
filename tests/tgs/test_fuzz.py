"""Seeded mutations of real scripts through tgs_interp: every run ends with status 0 and a whole, consistent
output, or status 2, a message and nothing written; never a traceback."""
from __future__ import annotations

import json
import random
import re
from pathlib import Path

import pytest

from projections.files import stale_temporaries
from tgs import read_script
from tgs.cli import main
from tgs.script import COMMANDS

DATA = Path(__file__).resolve().parent / "data"
FLIGHT = ('InitAnim "renders\\flight", 1\nZoom 1.2\nCamPos 100, 100, 4\nCamH 30\nFRend\nCamPos 120 140 5\n'
          'CamH 20\nExp 0.8\nSunDir 120 30\nCloudVel 2 90\nFRend\nCamPos 130, 180, 7\nCamP -5\nFRend\n')
AIMED = ('InitAnim "C:\\shots\\aim_", 10\nCamState 5, 5, 2, 0, 0, 0, 1.5, 1\nFRend\nCamPos 9 5 2\nTarPos 20 20 0\n'
         'FRend\nCamPos 12, 9, 3\nCamB 10\nZoom 2\nFRend\nCloudPos 3 4\nCamPos 15 9 3\nFRend\n')
# the real samples, and (twice as often) flights that reach the tweening and writing code
SEEDS = [p.read_text(encoding="latin-1") for p in sorted(DATA.glob("*.tgs"))] + [FLIGHT, AIMED] * 2
NUMBER = re.compile(r"(?<![\w.])[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
ODD_NUMBERS = ["1e308", "-1e308", "1e17", "99999999999999999999", "inf", "nan", "-inf", "NaN", "1e-320", "0", "-0",
               "-5", "-1", "1e9", "1000000001", "9999999", "10000000", "0.0000001", "1e400", "1.5", "2", "360"]
OPTIONS = [[], ["-n", "0"], ["-n", "3"], ["-n", "0", "-c", "6", "-f", "6"], ["-n", "1", "-s", "0.5", "-f", "2"],
           ["-n", "0", "-s", "0.5", "--width", "100", "--zero-parallax", "5", "-f", "1"],
           ["-n", "2", "--force-tween", "-c", "5", "-p", "30"], ["-n", "2", "--constant-speed"], ["-z", "3"],
           ["-n", "4", "--interp", "linear", "-f", "1"]]
CASES = 400


def mutate(text: str, rng: random.Random) -> bytes:
    lines = text.splitlines()
    for _ in range(rng.randint(1, 4)):
        kind = rng.choice([0, 0, 0, 0, 1, 2, 3, 4, 5, 6])  # odd numbers most often
        i = rng.randrange(len(lines)) if lines else 0
        if kind == 0 and lines:  # a number replaced by an odd one
            spans = list(NUMBER.finditer(lines[i]))
            if spans:
                m = rng.choice(spans)
                lines[i] = lines[i][:m.start()] + rng.choice(ODD_NUMBERS) + lines[i][m.end():]
        elif kind == 1 and lines:  # a truncated line
            lines[i] = lines[i][:rng.randrange(len(lines[i]) + 1)]
        elif kind == 2:  # binary garbage
            junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 24))).decode("latin-1")
            lines.insert(i, junk if rng.random() < 0.5 else (lines[i] if lines else "") + junk)
        elif kind == 3 and lines:  # a duplicated command, maybe many times
            lines[i:i] = [lines[i]] * rng.choice([1, 2, 50])
        elif kind == 4 and lines:  # a dropped line
            del lines[i]
        elif kind == 5:  # a random known command with random arguments
            name = rng.choice(sorted(COMMANDS))
            args = [rng.choice(ODD_NUMBERS + ['"x"', '"C:\\a b"', "", ","]) for _ in range(rng.randint(0, 9))]
            lines.insert(i, f"{name.lower() if rng.random() < 0.3 else name} {', '.join(args)}")
        else:  # a number anywhere in the line gets a prefix or suffix
            if lines:
                lines[i] = rng.choice(["-", "+", "", "."]) + lines[i] + rng.choice(["", "e", "e999", "x", ";c", '"'])
    eol = rng.choice(["\r\n", "\n", "\r"])
    return eol.join(lines).encode("latin-1", errors="replace") + (eol.encode() if rng.random() < 0.8 else b"")


def run(args, capsys):
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.err


def check_whole_output(out: Path) -> None:
    """The sidecar names exactly the scripts written, and each script renders the images it lists."""
    sides = list(out.glob("*.views.json"))
    assert len(sides) == 1
    side = json.loads(sides[0].read_text())
    written = {p.name for p in out.iterdir()}
    per_script: dict[str, list[int]] = {}
    for im in side["images"]:
        per_script.setdefault(im["script"], []).append(im["script_frame"])
    assert written == set(per_script) | {sides[0].name}
    for name, frames in per_script.items():
        assert [s.frame for s in read_script(out / name).states()] == frames


def test_mutated_scripts_exit_0_or_2_and_never_leave_partial_output(tmp_path, capsys):
    rng = random.Random(20261215)
    codes = {0: 0, 2: 0}
    for case in range(CASES):
        d = tmp_path / f"c{case}"
        d.mkdir()
        script = d / "m.tgs"
        data = mutate(rng.choice(SEEDS), rng)
        script.write_bytes(data)
        opts = rng.choice(OPTIONS)
        code, err = run([script, *opts, "-o", d / "out"], capsys)
        where = f"case {case}: {opts} on {data!r}: {err}"
        assert code in (0, 2), where
        assert "Traceback" not in err, where
        codes[code] += 1
        if code == 0:
            check_whole_output(d / "out")
        else:
            assert err.strip() and not (d / "out").exists(), where
        assert script.read_bytes() == data
    assert stale_temporaries(tmp_path) == []
    # the mutations are neither all harmless nor all fatal
    assert codes[0] > CASES // 10 and codes[2] > CASES // 10, codes


@pytest.mark.parametrize("seed", range(3))
def test_mutated_scripts_parse_or_fail_with_a_line(seed):
    from tgs import TgsError, parse_script

    rng = random.Random(seed)
    for _ in range(300):
        text = mutate(rng.choice(SEEDS), rng).decode("latin-1")
        try:
            s = parse_script(text, "m.tgs")
            s.states()
        except TgsError as e:
            assert e.file == "m.tgs" and (e.line is None or e.line >= 1)


def test_odd_option_values_exit_0_or_2(tmp_path, capsys):
    script = tmp_path / "flight.tgs"
    script.write_text(FLIGHT)
    needs = {"--width": ["-s", "0.5", "--zero-parallax", "5"], "--zero-parallax": ["-s", "0.5", "--width", "64"],
             "-s": [], "-p": ["-c", "6"], "-z": [], "-n": [], "--spacing": []}
    case = 0
    for option, extra in needs.items():
        for value in ODD_NUMBERS + ["99999", "100000", "65536", "65537", "-0.5", "abc", ""]:
            case += 1
            out = tmp_path / f"o{case}"
            code, err = run([script, f"{option}={value}", *extra, "-o", out], capsys)
            assert code in (0, 2) and "Traceback" not in err, (option, value, err)
            if code == 0:
                check_whole_output(out)
            else:
                assert err.strip() and not out.exists(), (option, value, err)
