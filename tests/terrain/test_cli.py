"""``farm terrain`` through click's runner and one real subprocess."""
from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import farm.cli
from farm.cli import cli
from terrain import read_heightfield

SUNSET = "/work/shared/samples/ter/sunset.ter"


def run(*args):
    return CliRunner().invoke(cli, ["terrain", *map(str, args)])


def test_info_prints_size_spacing_range():
    r = run("info", SUNSET)
    assert r.exit_code == 0, r.output
    assert "257 x 257 points" in r.output and "spacing   30 m" in r.output
    assert "-897.206 .. 965.252 m" in r.output and "HeightScale 63, BaseHeight 1" in r.output


@pytest.mark.parametrize("ext", ["exr", "png", "tif", "asc", "r16", "xyz", "ter"])
def test_convert_any_to_any(tmp_path, ext):
    out = tmp_path / f"s.{ext}"
    r = run("convert", SUNSET, out)
    assert r.exit_code == 0, r.output
    assert "largest change" in r.output
    back = tmp_path / "back.ter"
    assert run("convert", out, back).exit_code == 0
    a, b = read_heightfield(SUNSET), read_heightfield(back)
    assert np.max(np.abs(a.heights - b.heights)) < 0.05  # two quantisations at most
    info = run("info", out)
    assert info.exit_code == 0 and "257 x 257" in info.output


def test_truncated_input_clear_error_no_output(tmp_path):
    bad = tmp_path / "cut.ter"
    bad.write_bytes(open(SUNSET, "rb").read()[:5000])
    out = tmp_path / "out.exr"
    r = run("convert", bad, out)
    assert r.exit_code == 2
    assert f"error: {bad}: truncated" in r.output and "Traceback" not in r.output
    assert not out.exists()
    assert run("info", bad).exit_code == 2


def test_foreign_and_unknown(tmp_path):
    foreign = tmp_path / "x.ter"
    foreign.write_text("hello, I am text\n" * 10)
    r = run("info", foreign)
    assert r.exit_code == 2 and "not a Terragen file" in r.output
    r = run("convert", SUNSET, tmp_path / "x.jpg")
    assert r.exit_code == 2 and "unknown heightfield extension '.jpg'" in r.output
    assert not (tmp_path / "x.jpg").exists()
    r = run("info", tmp_path / "missing.asc")
    assert r.exit_code == 2 and "no such file" in r.output


def test_generate(tmp_path):
    out = tmp_path / "g.ter"
    r = run("generate", "fbm", out, "-p", "seed=3", "-p", "size=65", "-p", "height=500")
    assert r.exit_code == 0, r.output
    hf = read_heightfield(out)
    assert hf.shape == (65, 65) and hf.height_range()[1] == pytest.approx(500, abs=0.02)
    r = run("generate", "fbm", out, "-p", "octaves=0")
    assert r.exit_code == 2 and "octaves" in r.output
    assert run("generate", "fbm", out, "-p", "colour=red").exit_code == 2


def test_mill_writes_gcode_and_picture(tmp_path):
    out = tmp_path / "m.nc"
    r = run("mill", SUNSET, out, "--stock", "30,30,10", "--base", "2", "-r", "1", "--stepover", "1", "--resolution", "0.3")
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert text.startswith("(tgs-farm terrain milling job)") and text.rstrip().endswith("M30")
    assert (tmp_path / "m.png").stat().st_size > 10_000
    assert "model 30.0 x 30.0 mm" in r.output
    r = run("mill", SUNSET, tmp_path / "n.nc", "--stock", "30,30,5", "-z", "10")
    assert r.exit_code == 2 and "exaggeration" in r.output and not (tmp_path / "n.nc").exists()
    r = run("mill", SUNSET, tmp_path / "n.nc", "--stock", "30,30")
    assert r.exit_code == 2 and "3 numbers" in r.output


def test_terrain_star_modules_become_subcommands():
    from farm.cli.terrain import command

    for info in pkgutil.iter_modules(farm.cli.__path__):
        if info.name.startswith("terrain_"):
            sub = getattr(importlib.import_module(f"farm.cli.{info.name}"), "command", None)
            if sub is not None:
                assert command.commands.get(sub.name) is sub
    assert {"info", "convert", "mill", "generate"} <= set(command.commands)


def test_real_process_exit_code_and_stderr(tmp_path):
    bad = tmp_path / "bad.ter"
    bad.write_bytes(b"TERRAGENTERRAIN SIZE")
    p = subprocess.run([sys.executable, "-m", "farm.cli", "terrain", "info", str(bad)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "truncated" in p.stderr and "Traceback" not in p.stderr
