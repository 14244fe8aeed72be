"""The ``terrain`` package: every name the docs' module tables list is importable from it, lazily."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

import terrain

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def table_names(doc: str) -> list[tuple[str, str]]:
    """(module, name) for every name in the doc's `| module | public names |` table (parenthesised notes skipped)."""
    text = open(os.path.join(ROOT, "docs", doc), encoding="utf-8").read()
    table = text[text.index("| module | public names |"):].split("\n\n")[0].splitlines()[2:]
    out = []
    for row in table:
        module, names = (c.strip() for c in row.strip().strip("|").split("|"))
        names = re.sub(r"\([^)]*\)", "", names)  # attributes and notes in parentheses are not exports
        for token in re.findall(r"`([^`]+)`", names):
            out.append((module.strip("` …"), re.match(r"[A-Za-z_]\w*", token).group(0)))
    return out


@pytest.mark.parametrize("doc", ["terrain.md", "terrain-meshes.md"])
def test_every_name_in_the_docs_module_table_is_importable_from_terrain(doc):
    names = table_names(doc)
    assert len(names) > 20
    missing = [f"{module}: {name}" for module, name in names if not hasattr(terrain, name)]
    assert not missing, f"{doc} lists names terrain does not export: {missing}"
    for module, name in names:
        assert name in terrain.__all__
        if module.startswith("terrain.") and "…" not in module and module != "terrain.formats.ter":
            home = __import__(module, fromlist=[name])
            assert getattr(terrain, name) is getattr(home, name), f"terrain.{name} is not {module}.{name}"


def test_import_terrain_is_light_and_the_clashing_names_stay_functions():
    code = ("import sys, terrain; heavy = sorted(m for m in ('numba', 'scipy', 'OpenImageIO', 'matplotlib', "
            "'terrain.generators', 'terrain.sources') if m in sys.modules); print(heavy)\n"
            "import terrain.morph, terrain.pipe_erosion\n"
            "from terrain.morph import warp\n"
            "print(callable(terrain.morph) and terrain.morph.__module__, terrain.pipe_erosion.__module__)\n"
            "from terrain import read_ter, plan_milling, MillSettings\n"
            "print(read_ter.__module__, plan_milling.__module__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300,
                         env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "[]", f"import terrain loaded {lines[0]}"
    assert lines[1] == "terrain.morph terrain.pipe_erosion"
    assert lines[2] == "terrain.formats.ter terrain.milling.plan"


def test_unknown_names_fail_as_attribute_errors():
    with pytest.raises(AttributeError, match="no attribute 'read_terr'"):
        terrain.read_terr
    with pytest.raises(ImportError):
        from terrain import plan_milling_fast  # noqa: F401
    assert "plan_milling" in dir(terrain)


def doc_commands() -> list[str]:
    """The `farm terrain …` lines of terrain-meshes.md's command block and terrain.md's milling example."""
    meshes = open(os.path.join(ROOT, "docs", "terrain-meshes.md"), encoding="utf-8").read()
    block = meshes[meshes.index("## Command line"):].split("\n\n")[2]
    lines = [line.split("  #")[0].strip() for line in block.splitlines() if line.strip().startswith("farm terrain")]
    milling = open(os.path.join(ROOT, "docs", "terrain.md"), encoding="utf-8").read()
    lines += re.findall(r"`(farm terrain mill tests/data/[^`]+)`", milling)
    return lines


def test_the_docs_terrain_commands_run_as_written(tmp_path):
    import shlex
    import shutil

    from click.testing import CliRunner

    from farm.cli import cli

    commands = doc_commands()
    assert len(commands) == 9 and not any("../shared" in c for c in commands)
    (tmp_path / "tests" / "data").mkdir(parents=True)
    shutil.copy(os.path.join(ROOT, "tests", "data", "sunset.ter"), tmp_path / "tests" / "data")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for command in commands:
            res = CliRunner().invoke(cli, shlex.split(command)[1:])
            assert res.exit_code == 0, f"{command}\n{res.output}"
    finally:
        os.chdir(cwd)
    for name in ("survey.xyz", "kept.xyz", "tin.obj", "dem.exr", "sunset_lod2.stl", "print.stl", "survey.ply",
                 "c.svg", "c.geojson", "c.png", "sunset.nc"):
        assert (tmp_path / name).stat().st_size > 0, name
