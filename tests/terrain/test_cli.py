"""``farm terrain`` through click's runner and one real subprocess."""
from __future__ import annotations

from pathlib import Path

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

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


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
    assert (tmp_path / "m.toolpath.png").stat().st_size > 10_000
    assert "model 30.0 x 30.0 mm" in r.output
    r = run("mill", SUNSET, tmp_path / "n.nc", "--stock", "30,30,5", "-z", "10")
    assert r.exit_code == 2 and "exaggeration" in r.output and not (tmp_path / "n.nc").exists()
    r = run("mill", SUNSET, tmp_path / "n.nc", "--stock", "30,30")
    assert r.exit_code == 2 and "3 numbers" in r.output


def test_mill_never_draws_its_picture_over_the_input(tmp_path):
    # issue 12: `farm terrain mill dem.png dem.nc` drew the toolpath picture over dem.png (OUT's stem + .png)
    dem = tmp_path / "dem.png"
    assert run("convert", SUNSET, dem).exit_code == 0
    before = dem.read_bytes()
    mill = ["--stock", "20,20,8", "--base", "2", "-r", "1", "--stepover", "2", "--resolution", "0.5", "--no-roughing"]
    r = run("mill", dem, tmp_path / "dem.nc", *mill)
    assert r.exit_code == 0, r.output
    assert dem.read_bytes() == before and (tmp_path / "dem.toolpath.png").exists()
    for args in (["--picture", dem], []):
        out = tmp_path / ("dem.png" if not args else "other.nc")
        r = run("mill", dem, out, *mill, *args)
        assert r.exit_code == 2 and "is also an input" in r.output, r.output
        assert dem.read_bytes() == before


@pytest.mark.parametrize("command", [
    ["convert", "{t}", "{t}"],
    ["convert", "{t}", "{link}"],
    ["contours", "{t}", "{tmp}/c.svg", "{t}", "-i", "100"],
    ["contours", "{t}", "{tmp}/c.svg", "{tmp}/c.svg", "-i", "100"],
    ["sketch", "{tmp}/s.yaml", "-o", "{t}", "--base", "{t}", "--camera", "{{position: [0, -10, 50]}}"],
    ["thin", "{tmp}/p.xyz", "{tmp}/p.xyz", "-d", "5"],
])
def test_no_terrain_command_writes_over_its_input(tmp_path, command):
    t = tmp_path / "t.exr"
    assert run("convert", SUNSET, t).exit_code == 0
    (tmp_path / "link.exr").symlink_to(t)
    (tmp_path / "s.yaml").write_text("strokes: []\n")
    (tmp_path / "p.xyz").write_text("0 0 1\n10 0 2\n0 10 3\n")
    files = {p: p.read_bytes() for p in tmp_path.iterdir()}
    args = [a.format(t=t, link=tmp_path / "link.exr", tmp=tmp_path) for a in command]
    r = run(*args)
    assert r.exit_code == 2, r.output
    assert "is also an input" in r.output or "two outputs are the same file" in r.output
    assert "Traceback" not in r.output
    assert {p: p.read_bytes() for p in tmp_path.iterdir()} == files


def test_convert_to_ter_says_what_it_cannot_keep(tmp_path):
    from terrain import Heightfield, write_heightfield
    from terrain.formats import convert

    z = np.add.outer(np.arange(40.0), np.arange(50.0)).astype(np.float32)
    holes = np.zeros(z.shape, bool)
    holes[5:8, 10:12] = True
    src = tmp_path / "geo.exr"
    write_heightfield(src, Heightfield(np.where(holes, np.nan, z), 10.0, (431000.0, 4581000.0), holes))
    out = tmp_path / "geo.ter"
    r = run("convert", src, out)  # no-data into .ter: refused unless a fill height is given
    assert r.exit_code == 2 and "6 no-data points" in r.output and "--fill-nodata" in r.output
    assert not out.exists()
    r = run("convert", src, out, "--fill-nodata", "-5")
    assert r.exit_code == 0, r.output
    assert "warning: " in r.output and "origin (431000, 4.581e+06)" in r.output
    assert "no-data: 6 points" in r.output and "filled with -5 m" in r.output and "precision" in r.output
    back = read_heightfield(out)
    assert back.origin == (0.0, 0.0) and np.allclose(back.heights[holes], -5.0, atol=0.01)
    c = convert(src, tmp_path / "again.ter", nodata_fill=0.0)  # the library says the same
    assert any("origin" in x for x in c.losses) and any("no-data" in x for x in c.losses)
    assert convert(src, tmp_path / "geo.asc").losses == ()  # .asc keeps origin, no-data and every digit


def test_validate_reads_a_file_terrain_header_like_the_readers(tmp_path):
    from terrain.sources import FileSource

    cut = tmp_path / "cut.ter"
    cut.write_bytes(open(SUNSET, "rb").read()[:5000])
    assert [f for f, _ in FileSource(path=str(cut)).validate()] == ["path"]
    assert "truncated" in FileSource(path=str(cut)).validate()[0][1]
    assert FileSource(path=SUNSET).validate() == []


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


def test_farm_validate_refuses_a_truncated_terrain_file(tmp_path):
    # issue 12: validate accepted a truncated terrain file that every run then failed on
    (tmp_path / "cut.ter").write_bytes(open(SUNSET, "rb").read()[:5000])
    import os

    example = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "flight.yaml")
    spec = open(example).read().replace(
        "fbm: {seed: 7, size: 257, cell: 30, height: 1400, octaves: 8}", "file: {path: cut.ter}")
    (tmp_path / "s.yaml").write_text(spec.replace("output: ../renders/flight", "output: out"))
    r = CliRunner().invoke(cli, ["validate", str(tmp_path / "s.yaml")])
    assert r.exit_code == 2, r.output
    assert "terrain.file.path" in r.output and "truncated: ALTW claims 66,049 heights" in r.output
