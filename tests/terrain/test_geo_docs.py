"""docs/terrain-geo.md runs as written: its commands, its job spec and its Python block, on SRTM tiles made here.

The tiles (tests/terrain/_geo_data.py ``srtm_tiles``) are N36W085.hgt with the real Jacksboro DEM in its
place and N36W084.hgt, synthetic hills. Commands are found by tests/test_docs_commands.py's own reader
(the same lines it classifies). The one reduction: the doc's job spec runs with frames 0-1 at 64 × 36.
"""
from __future__ import annotations

import importlib
import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ._geo_data import srtm_tiles

ROOT = Path(__file__).resolve().parents[2]
DOC = "docs/terrain-geo.md"


def _doc_commands():
    """The doc's command lines, without prose mentions of a bare command (`farm validate` and `farm plan` …)."""
    spec = importlib.util.spec_from_file_location("_docs_commands_for_geo", ROOT / "tests" / "test_docs_commands.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return [s for s in module.shown_commands(DOC) if module._operands(s.command) != []]


def _run(command: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run(command, shell=True, cwd=cwd, capture_output=True, text=True, timeout=600, env=env,
                          executable="/bin/bash")


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("geodoc")
    srtm_tiles(d)
    text = (ROOT / DOC).read_text(encoding="utf-8")
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", text, re.S) if "dem:" in b)
    name = re.match(r"# (\S+\.yaml)", block).group(1)
    data = yaml.safe_load(block)
    data.update({"frames": "0-1", "view": {"mono": {"width": 64, "height": 36}}})
    data["camera"]["keyframes"][-1]["frame"] = 1
    (d / name).write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return d


def test_every_command_of_the_doc_runs(work):
    shown = _doc_commands()
    commands = [s.command for s in shown]
    assert {c.split()[1] for c in commands if c.startswith("farm")} >= {"terrain", "validate", "run"}
    for s in shown:
        if s.command.startswith("python benchmarks/"):
            continue  # test_docs_commands starts it with --help; test_the_benchmark_command_runs runs it
        out = _run(s.command, work)
        assert out.returncode == 0, f"{s}\n{out.stdout}{out.stderr}"
    assert (work / "N36W085.exr").stat().st_size > 0 and (work / "CUMBERLAND.exr").stat().st_size > 0
    assert sorted(p.name for p in (work / "renders").glob("cumberland.*.png")) == ["cumberland.0000.png",
                                                                                  "cumberland.0001.png"]


def test_the_info_output_is_what_the_doc_shows(work):
    text = (ROOT / DOC).read_text(encoding="utf-8")
    shown = [ln.strip() for ln in text[text.index("    file        N36W085.hgt"):].split("\n\n")[0].splitlines()]
    out = _run("farm terrain info N36W085.hgt", work)
    printed = [ln.strip() for ln in out.stdout.splitlines() if not ln.startswith("heights")]
    assert printed == shown


def test_the_python_block_runs(work):
    text = (ROOT / DOC).read_text(encoding="utf-8")
    code = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "read_dem" in b)
    out = _run(f"{shlex.quote(sys.executable)} -c {shlex.quote(code + chr(10) + 'print(georef, round(float(height), 1))')}",
               work)
    assert out.returncode == 0, out.stderr
    assert "GeoRef(crs='EPSG:32616'" in out.stdout and "crs         EPSG:4326" in out.stdout


def test_the_benchmark_command_runs(work):
    command = next(s.command for s in _doc_commands() if s.command.startswith("python benchmarks/bench_geo.py"))
    out = _run(command.replace("python ", f"{shlex.quote(sys.executable)} ", 1) + " --repeat 1", ROOT)
    assert out.returncode == 0, out.stderr
    assert re.search(r"time ratio ours/bare [\d.]+ .*our peak [\d.]+ x the output", out.stdout), out.stdout


def test_the_docs_module_table_names_what_terrain_geo_exports():
    import terrain.geo

    text = (ROOT / DOC).read_text(encoding="utf-8")
    table = text[text.index("| module | public names |"):].split("\n\n")[0].splitlines()[2:]
    found = 0
    for row in table:
        module, names = (c.strip() for c in row.strip().strip("|").split("|"))
        home = importlib.import_module(module.strip("`"))
        for name in re.findall(r"`([A-Za-z_]\w*)`", re.sub(r"\([^)]*\)", "", names)):
            assert getattr(terrain.geo, name) is getattr(home, name), f"terrain.geo.{name} is not {module}.{name}"
            found += 1
    assert found >= 18


def test_import_terrain_geo_is_light():
    code = ("import sys, terrain.geo, terrain.geo.georef; "
            "print(sorted(m for m in ('rasterio', 'pyproj', 'pyogrio', 'shapely') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
