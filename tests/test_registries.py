"""Every extension point is one ``projections.registry.Registry``: lazy, documented, and strict about names.

Renderers, task kinds, terrain sources and eroders, frame image formats,
heightfield file formats, rigs and projections: each is a Registry declared in
its package's manifest; listing the names imports none of the entries (so
``farm validate`` loads no numba kernel it does not need); an unknown name is
an ``UnknownName`` listing the options, a spec problem at its YAML path, and
exit 2 from the CLI. docs/extending.md's examples run here.
"""
from __future__ import annotations

import ast
import dataclasses
import doctest
import importlib
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from projections.registry import Registry, UnknownName

ROOT = Path(__file__).resolve().parent.parent

#: (module, attribute) of every registry a user can extend.
REGISTRIES = [
    ("farm.renderers", "RENDERERS"),
    ("farm.tasks", "TASK_KINDS"),
    ("terrain.manifest", "SOURCES"),
    ("terrain.manifest", "ERODERS"),
    ("projections.image_formats", "OUTPUT_FORMATS"),
    ("terrain.formats", "FORMATS"),
    ("projections", "RIGS"),
    ("projections.proj", "PROJECTIONS"),
]


def _registry(module: str, attribute: str) -> Registry:
    return getattr(importlib.import_module(module), attribute)


def _python(code: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (what it imports is its own)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


# ---------------------------------------------------------------- one shape

@pytest.mark.parametrize("module,attribute", REGISTRIES)
def test_every_extension_point_is_a_registry(module, attribute):
    reg = _registry(module, attribute)
    assert isinstance(reg, Registry), f"{module}.{attribute} is a {type(reg).__name__}"
    assert len(reg) == len(reg.names()) > 0


def test_old_names_are_the_same_tables():
    import jobs.spec
    import projections.imageio
    import terrain
    import terrain.manifest
    import terrain.sources

    assert terrain.SOURCES is terrain.manifest.SOURCES is terrain.sources.SOURCES
    assert terrain.ERODERS is terrain.manifest.ERODERS is terrain.sources.ERODERS
    assert jobs.spec.IMAGE_EXTENSIONS is projections.imageio.OUTPUT_FORMATS
    assert projections.imageio.OUTPUT_FORMATS is _registry("projections.image_formats", "OUTPUT_FORMATS")


@pytest.mark.parametrize("module,attribute", REGISTRIES)
def test_every_entry_loads_and_lives_where_its_target_says(module, attribute):
    reg = _registry(module, attribute)
    for name in reg:
        obj = reg[name]
        assert reg[name] is obj  # loaded once
        if not hasattr(obj, "__qualname__"):
            continue  # an entry given as an object (an OutputFormat, a Format) has no import location
        where, _, path = reg.target(name).partition(":")
        found = importlib.import_module(where)
        for part in path.split("."):
            found = getattr(found, part)
        assert found is obj or found == obj, (name, reg.target(name))


@pytest.mark.parametrize("attribute", ["SOURCES", "ERODERS"])
def test_terrain_entries_are_documented_frozen_spec_dataclasses(attribute):
    import terrain.manifest

    method = "build" if attribute == "SOURCES" else "apply"
    for name, cls in getattr(terrain.manifest, attribute).items():
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, name
        assert callable(getattr(cls, method, None)), f"{name} has no {method}()"
        assert all(f.metadata.get("doc") for f in dataclasses.fields(cls)), f"{name} has an undocumented field"


def test_renderers_declare_the_passes_they_produce():
    from farm.renderers import RENDERERS
    from projections.image_formats import PASSES

    for name, cls in RENDERERS.items():
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, name
        assert isinstance(cls.PASSES, frozenset) and "rgb" in cls.PASSES and cls.PASSES <= set(PASSES), name
    assert RENDERERS["builtin"].PASSES == set(PASSES)
    assert RENDERERS["terragen"].PASSES == {"rgb", "alpha"}  # no depth, normal or coverage from Terragen


@pytest.mark.parametrize("module", ["farm.renderers", "farm.renderers.builtin.settings", "farm.tasks",
                                    "terrain.manifest", "projections.image_formats"])
def test_docstring_examples(module):
    result = doctest.testmod(importlib.import_module(module))
    assert result.attempted > 0 and result.failed == 0


# ---------------------------------------------------------------- lazy

def test_listing_names_imports_no_entry():
    got = _python("""
        import json, sys
        from farm.renderers import RENDERERS
        from farm.tasks import TASK_KINDS
        from terrain.manifest import ERODERS, SOURCES
        from projections.image_formats import OUTPUT_FORMATS
        from terrain.formats import FORMATS
        from projections.registry import UnknownName
        for reg in (RENDERERS, TASK_KINDS, SOURCES, ERODERS, OUTPUT_FORMATS, FORMATS):
            names = list(reg) + list(reg.names())
            assert names and all(n in reg for n in names) and "no such name" not in reg
            [reg.target(n) for n in names]
            try:
                reg["no such name"]
            except UnknownName:
                pass
        heavy = ["numba", "scipy", "distributed", "farm.renderers.builtin.settings", "farm.renderers.terragen",
                 "farm.tasks.render", "farm.tasks.assemble", "terrain.sources", "terrain.erosion",
                 "terrain.morph_sources", "terrain.gridding", "terrain.formats.ter", "terrain.formats.image"]
        print(json.dumps([m for m in heavy if m in sys.modules]))
    """)
    assert got.returncode == 0, got.stderr
    assert json.loads(got.stdout) == []


def test_a_lookup_imports_that_entry_alone():
    got = _python("""
        import json, sys
        from terrain.formats import format_for
        from terrain.manifest import SOURCES
        SOURCES["fbm"], format_for("a.ter").read
        terrain = [m for m in ("numba", "OpenImageIO", "terrain.generators", "terrain.morph_sources",
                               "terrain.formats.image", "terrain.formats.asc") if m in sys.modules]
        from farm.renderers import RENDERERS
        RENDERERS["builtin"]
        farm = [m for m in ("numba", "farm.renderers.builtin.kernel", "farm.renderers.builtin.renderer",
                            "farm.renderers.terragen") if m in sys.modules]
        print(json.dumps([terrain, farm, "terrain.formats.ter" in sys.modules]))
    """)
    assert got.returncode == 0, got.stderr
    assert json.loads(got.stdout) == [[], [], True]


def test_every_terrain_source_class_imports_without_numba_scipy_or_openimageio():
    # validating a spec loads its source's class; the kernels load when the terrain is built
    got = _python("""
        import json, sys
        from terrain.manifest import SOURCES
        classes = [SOURCES[name] for name in SOURCES]
        print(json.dumps([m for m in ("numba", "scipy", "OpenImageIO") if m in sys.modules]))
    """)
    assert got.returncode == 0, got.stderr
    assert json.loads(got.stdout) == []


def test_sources_and_morph_sources_import_each_other_no_more():
    # terrain/sources.py used to end by importing morph_sources and gridding to register them,
    # and morph_sources imported sources back; now neither needs the other to be a spec entry.
    got = _python("""
        import json, sys
        import terrain.sources
        first = [m for m in ("terrain.morph_sources", "terrain.gridding", "terrain.erosion") if m in sys.modules]
        for m in [m for m in sys.modules if m.startswith("terrain.") and m not in ("terrain.errors", "terrain.heightfield")]:
            del sys.modules[m]
        import terrain.morph_sources
        print(json.dumps([first, "terrain.sources" in sys.modules, "terrain.erosion" in sys.modules]))
    """)
    assert got.returncode == 0, got.stderr
    assert json.loads(got.stdout) == [[], False, False]


_VALIDATE = """
    import json, resource, sys
    sys.argv = ["farm", "validate", "examples/flight.yaml"]
    from farm.cli import main
    try:
        main()
    except SystemExit as exc:
        code = exc.code
    print(json.dumps({"code": code, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "loaded": [m for m in ("numba", "OpenImageIO", "distributed", "dask", "scipy",
                                             "farm.renderers.builtin.kernel", "terrain.generators") if m in sys.modules]}))
"""


def test_farm_validate_loads_no_numba_and_no_distributed():
    got = _python(_VALIDATE)
    assert got.returncode == 0, got.stderr
    out = json.loads(got.stdout.strip().splitlines()[-1])
    assert out["code"] in (0, None), got.stderr
    for heavy in ("numba", "distributed", "scipy", "farm.renderers.builtin.kernel", "terrain.generators"):
        assert heavy not in out["loaded"], (heavy, out)


def test_farm_validate_loads_no_openimageio_or_dask():
    loaded = json.loads(_python(_VALIDATE).stdout.strip().splitlines()[-1])["loaded"]
    assert "OpenImageIO" not in loaded and "dask" not in loaded


# ---------------------------------------------------------------- unknown names

GOOD = """\
name: t
output: out
frames: 0-1
terrain:
  fbm: {seed: 1, size: 33, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [400, -200, 900], heading: 0, pitch: -20, fov: 60}
    - {frame: 1, position: [420, -200, 900], heading: 0, pitch: -20, fov: 60}
view:
  mono: {width: 32, height: 16}
render:
  engine: builtin
  format: png
"""


def _problems(text: str, tmp_path: Path) -> list[str]:
    from farm import load_spec
    from jobs import SpecValidationError

    path = tmp_path / "job.yaml"
    path.write_text(text)
    try:
        load_spec(str(path))
    except SpecValidationError as exc:
        return [str(p) for p in exc.problems]
    return []


@pytest.mark.parametrize("old,new,where,module,attribute", [
    ("engine: builtin", "engine: bultin", "render.engine", "farm.renderers", "RENDERERS"),
    ("format: png", "format: pgn", "render.format", "projections.image_formats", "OUTPUT_FORMATS"),
    ("  fbm:", "  fmb:", "terrain.fmb", "terrain.manifest", "SOURCES"),
    ("height: 500}", "height: 500}\n  erode: {thermall: {}}", "terrain.erode.thermall", "terrain.manifest", "ERODERS"),
    ("  mono:", "  mnoo:", "view.mnoo", "projections", "RIGS"),
])
def test_an_unknown_name_in_a_spec_lists_every_option(tmp_path, old, new, where, module, attribute):
    assert _problems(GOOD, tmp_path) == []
    got = _problems(GOOD.replace(old, new), tmp_path)
    known = ", ".join(_registry(module, attribute).names())
    assert any(g.startswith(f"{where}: unknown ") and f"(known: {known})" in g and "did you mean '" in g
               for g in got), got


def test_an_unknown_task_kind_is_unknown_name_and_never_retried():
    from farm.tasks import TASK_KINDS, run
    from farm.worker import is_retryable
    from jobs.graph import Task

    known = ", ".join(map(re.escape, TASK_KINDS.names()))
    with pytest.raises(UnknownName, match=rf"unknown task kind 'rendr' \(known: {known}\); did you mean 'render'\?") as info:
        run(Task("x", "rendr", 0, {}), "/nonexistent")
    assert not is_retryable(info.value) and "rendr" not in TASK_KINDS


def test_an_unknown_heightfield_extension_names_the_file_and_the_options():
    from terrain.errors import TerrainFormatError
    from terrain.formats import FORMATS, format_for

    with pytest.raises(TerrainFormatError) as info:
        format_for("dem.tre")
    assert info.value.path == "dem.tre"
    assert f"unknown heightfield extension '.tre' (known: {', '.join(sorted(FORMATS))}); did you mean '.ter'?" in str(info.value)


def test_an_entry_that_cannot_be_imported_is_a_spec_problem():
    from jobs.schema import Builder, _Invalid
    from jobs.yamlsource import load_located

    located = load_located("terrain: {broken: {}}\n", "/tmp/job.yaml")
    b = Builder(located, "/tmp")
    reg = Registry("terrain source", {"broken": "no_such_module_for_this_test:Thing"})
    with pytest.raises(_Invalid):
        b.build_choice(reg, located.data["terrain"], "terrain", "terrain source")
    assert [str(p) for p in b.problems] == [
        "terrain.broken: the terrain source 'broken' cannot be loaded: No module named "
        "'no_such_module_for_this_test' (/tmp/job.yaml:1)"]


def test_cli_unknown_names_exit_2_without_a_traceback(tmp_path):
    spec = tmp_path / "job.yaml"
    spec.write_text(GOOD.replace("engine: builtin", "engine: povray"))
    got = subprocess.run([sys.executable, "-m", "farm.cli", "validate", str(spec)], capture_output=True, text=True,
                         timeout=300)
    assert got.returncode == 2 and "Traceback" not in got.stderr
    assert "render.engine: unknown renderer 'povray' (known: builtin, terragen)" in got.stderr
    got = subprocess.run([sys.executable, "-m", "farm.cli", "terrain", "generate", "fmb", str(tmp_path / "t.exr")],
                         capture_output=True, text=True, timeout=300)
    assert got.returncode == 2 and "Traceback" not in got.stderr and "'fbm'" in got.stderr
    assert not (tmp_path / "t.exr").exists()


def _cli_choices() -> list[tuple[str, int, set[str]]]:
    """(file, line, names) of every click.Choice given a literal list in farm/cli."""
    out = []
    for path in sorted((ROOT / "farm" / "cli").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "Choice" and node.args
                    and isinstance(node.args[0], (ast.List, ast.Tuple))):
                names = {e.value for e in node.args[0].elts if isinstance(e, ast.Constant)}
                out.append((f"farm/cli/{path.name}", node.lineno, names))
    return out


@pytest.mark.parametrize("module,attribute", REGISTRIES)
def test_no_cli_choice_hard_codes_a_registry(module, attribute):
    names = set(_registry(module, attribute).names())
    clashes = [(f, line, sorted(n & names)) for f, line, n in _cli_choices() if n & names]
    assert clashes == [], f"hard-coded {attribute} names in click.Choice: {clashes}"


# ---------------------------------------------------------------- passes a renderer cannot produce

def test_a_pass_the_renderer_cannot_produce_is_refused(tmp_path):
    world = tmp_path / "world.tgw"
    world.write_bytes(b"TERRAGEN")
    terragen = GOOD.replace("engine: builtin\n  format: png", f"engine: terragen\n  world: {world}\n  format: exr")
    assert _problems(terragen, tmp_path) == []
    got = _problems(terragen.replace("format: exr", "format: exr\n  passes: [rgb, alpha, depth, coverage]"), tmp_path)
    assert len(got) == 1 and got[0].startswith(
        "render.passes: the terragen renderer cannot produce the depth, coverage passes (it produces rgb, alpha)"), got
    every = GOOD.replace("format: png", "format: exr\n  passes: [rgb, alpha, depth, coverage, normal]")
    assert _problems(every, tmp_path) == []  # the builtin renderer produces every pass


def test_a_renderer_that_does_not_declare_passes_is_not_second_guessed(tmp_path):
    from jobs.spec import parse_spec

    @dataclasses.dataclass(frozen=True)
    class Plain:
        samples: int = dataclasses.field(default=1, metadata={"doc": "samples"})

    text = GOOD.replace("format: png", "format: exr\n  passes: [rgb, depth]")
    spec = parse_spec(text, str(tmp_path / "job.yaml"), {"builtin": Plain})
    assert spec.render.passes == ("rgb", "depth")


# ---------------------------------------------------------------- the docs

def test_the_extending_doc_runs_as_written(tmp_path):
    doc = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, re.S)
    assert len(blocks) >= 8
    script = tmp_path / "extending.py"
    script.write_text("\n".join(blocks) + '\nprint("extending: ok")\n')
    got = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert got.returncode == 0 and got.stdout.strip().endswith("extending: ok"), got.stderr
    for kind in ("renderer", "terrain source", "eroder", "projection", "frame image format", "heightfield file format",
                 "task kind"):
        assert f"## A {kind}" in doc or f"## An {kind}" in doc, kind


def test_a_renderer_that_cannot_be_imported_is_a_spec_problem(tmp_path):
    from jobs import SpecValidationError
    from jobs.spec import parse_spec

    renderers = Registry("renderer", {"builtin": "no_such_renderer_module_for_this_test:Settings"})
    with pytest.raises(SpecValidationError) as info:
        parse_spec(GOOD, str(tmp_path / "job.yaml"), renderers)
    assert [p.path for p in info.value.problems] == ["render.engine"]
    assert "the renderer 'builtin' cannot be loaded: No module named 'no_such_renderer_module_for_this_test'" in str(
        info.value.problems[0])


def test_a_registry_get_gives_the_default_for_an_unknown_name():
    from terrain.manifest import SOURCES

    assert SOURCES.get("no such source") is None
