"""Every shell command README.md and docs/*.md show runs as written, or is checked for what it names.

The docs are read here, not copied: every command line in a code block (``$ `` prompts, or lines that
start with ``farm``, ``tgs_interp``, ``python``, ``pip``, ``pytest``, ``Terragen.exe`` or ``tgdcli``) and
every such inline code span is found, and `test_the_docs_show_commands_and_each_is_checked` fails when
one is checked by nothing: neither by a test here (`RUNS`, synopses, pip/pytest lines) nor by the tests
beside the code that already run a doc's commands (tests/tgs/test_docs.py for docs/tgs.md,
tests/farm/test_stitch_cli.py for ``farm stitch`` lines, tests/terrain/test_package.py for the
terrain docs' command block), whose own command lists must hold it.

How each kind is checked:

- concrete commands run as real subprocesses in a temporary folder holding copies of `examples/` and the
  shipped fixtures (`tests/data/sunset.ter`), and their promised outputs are checked;
- synopses (``farm validate SPEC``, ``farm run SPEC [--workers N]``, ``farm terrain info FILE...``) name a
  command and options: the command must exist and its ``--help`` must list every option named;
- Terragen's own command lines (Terragen.exe, tgdcli; not installed here) must be the adapter's templates
  (`farm.renderers.terragen.TEMPLATES`) with the placeholders filled in;
- ``pip install`` lines: the extras they name exist in pyproject.toml (pip is not run);
- ``pytest`` lines: the README's is the command `.ci/run` runs, others collect the tests they name.

Reductions (applied in one place each, named where they are applied):

- ``farm run examples/flight.yaml`` (48 frames at 480x270) runs as written (20-60 s on a busy two-core
  machine). ``farm run examples/dome.yaml`` (12 dome masters of 1024², about 45 s) runs as written in
  the ``slow`` tests; the default suite runs the same command line on a copy of the spec with two
  frames and smaller images (`REDUCED`).
- ``python benchmarks/bench_*.py`` runs for minutes: each benchmark is started with ``--help`` (it
  imports what it needs and parses its options, and every option the docs name must be listed).
- Paths in the sample sessions of docs/farm-visibility.md (``/renders/flight``) are mapped to a real
  job run here (the flight job also stands in for the sessions' ``tiny``, whose failure is not staged);
  the printed lines are compared by their shape and labels, not their numbers.

Beside the commands: the Python names, spec keys and repository files the docs cite exist, no doc cites
``../shared/`` (a clone has none of it), and the examples, spec comments and interfaces are as described.
"""
from __future__ import annotations

import functools
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md"] + sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))
PROGRAMS = ("farm", "tgs_interp", "python", "pip", "pytest", "Terragen.exe", "tgdcli")


@dataclass(frozen=True)
class Shown:
    """One command as a doc shows it."""

    doc: str
    line: int
    command: str
    output: tuple[str, ...] = ()  # the lines a console block shows after the command

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}: {self.command}"


def _is_command(text: str) -> bool:
    word = text.split(maxsplit=1)[0] if text.strip() else ""
    return word in PROGRAMS


def _clean(text: str) -> list[str]:
    """A shown line as the commands it runs: the trailing ``# comment`` dropped, split at ``&&``."""
    text = re.sub(r"\s+#\s.*$", "", text.strip())
    return [part.strip() for part in text.split("&&") if part.strip()]


def _block_commands(doc: str, first_line: int, lines: list[str]) -> list[Shown]:
    out: list[Shown] = []
    i = 0
    while i < len(lines):
        raw = lines[i].strip()
        start = first_line + i
        while raw.endswith("\\") and i + 1 < len(lines):  # a continued line
            i += 1
            raw = raw[:-1].rstrip() + " " + lines[i].strip()
        i += 1
        # a synopsis continued on an indented line: "                    [--noise 8 ...]"
        while _is_command(raw) and i < len(lines) and lines[i][:1] == " " and lines[i].strip()[:1] in "[-":
            raw = raw + " " + lines[i].strip()
            i += 1
        prompt = raw.startswith("$ ")
        if prompt:
            raw = raw[2:]
        elif not _is_command(raw):
            continue
        output: list[str] = []
        if prompt:  # what the console shows until the next prompt
            while i < len(lines) and not lines[i].startswith("$ "):
                output.append(lines[i])
                i += 1
        out += [Shown(doc, start, c, tuple(output)) for c in _clean(raw)]
    return out


def shown_commands(doc: str) -> list[Shown]:
    """Every command `doc` shows: in fenced and indented code blocks, and in inline code."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    lines = text.splitlines()
    found: list[Shown] = []
    prose: list[str] = []  # the text outside code blocks, for inline code
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            lang = line[3:].strip()
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            if lang not in ("yaml", "python", "json", "tgs"):
                found += _block_commands(doc, i + 2, lines[i + 1:end])
            prose += [""] * (end - i + 1)
            i = end + 1
            continue
        if line.startswith("    ") and (i == 0 or not lines[i - 1].strip()) and not line.lstrip().startswith(("-", "*", "|")):
            end = i
            while end < len(lines) and (lines[end].startswith("    ") or not lines[end].strip()):
                end += 1
            found += _block_commands(doc, i + 1, [ln[4:] for ln in lines[i:end]])
            prose += [""] * (end - i)
            i = end
            continue
        prose.append(line)
        i += 1
    joined = "\n".join(prose)
    for m in re.finditer(r"`([^`]+)`", joined):
        span = " ".join(m.group(1).split())
        if _is_command(span):
            line = joined.count("\n", 0, m.start()) + 1
            found += [Shown(doc, line, c) for c in _clean(span)]
    return found


ALL = [s for doc in DOCS for s in shown_commands(doc)]


# --- what kind of command a shown line is ---------------------------------------------------------

#: A word a synopsis puts where the user fills something in: SPEC, OUTPUT, FILE..., X,Y,Z, OUT.nc, ….
_PLACEHOLDER = re.compile(r"(?<![\w-])[A-Z][A-Z0-9_]*(?:[.,][A-Za-z0-9_]+)*(?![\w])|…|\.\.\.|\[options\]|tcp://host:")
#: Inline mentions of one option with a letter for its value, as prose uses them ("`tgs_interp -p p` equals tilt p").
FRAGMENTS = {"tgs_interp -p p", "tgs_interp -p t"}


def _synopsis_text(command: str) -> str:
    """A synopsis line without the description a doc puts beside it (three or more spaces away)."""
    return re.split(r"\s{3,}", command.strip())[0]


def is_synopsis(command: str) -> bool:
    unquoted = re.sub(r"\"[^\"]*\"|'[^']*'", "''", command)  # "D:\\" is a value, not a placeholder
    return bool(_PLACEHOLDER.search(unquoted)) or command in FRAGMENTS or _operands(command) == []


def _operands(command: str) -> list[str] | None:
    """For a farm command, the words after its subcommand (None: not a farm command)."""
    words = command.split()
    if words[0] != "farm":
        return None if words[0] != "tgs_interp" else words[1:]
    import click

    from farm.cli import cli

    node, i = cli, 1
    while isinstance(node, click.Group) and i < len(words) and words[i] in node.commands:
        node, i = node.commands[words[i]], i + 1
    return words[i:]


def _pip_extras(command: str) -> list[str]:
    return [e.strip() for m in re.findall(r"\[([^\]]+)\]", command) for e in m.split(",")]


def classify(shown: Shown) -> str:
    """How a shown command is checked; "" when nothing checks it."""
    c = shown.command
    if c.startswith("pip install"):
        return "pip"
    if c.split()[0] in ("Terragen.exe", "tgdcli"):
        return "terragen"
    if c.startswith("pytest"):
        return "pytest"
    if shown.doc == "docs/tgs.md" and c.startswith("tgs_interp ") and not is_synopsis(c):
        return "covered:tgs"
    if c.startswith("farm stitch ") and not is_synopsis(re.sub(r"\[[^\]]*\]", "", c)):
        return "covered:stitch"
    if shown.doc in ("docs/terrain-meshes.md", "docs/terrain.md") and c.startswith("farm terrain ") \
            and not is_synopsis(c):
        return "covered:terrain"
    for kind, pattern in RUNS.items():
        if re.fullmatch(pattern, c):
            return kind
    if is_synopsis(c):
        return "synopsis"
    return ""


#: Concrete commands this file runs, by the kind of test that runs them.
RUNS = {
    "example": r"farm run examples/\w+\.yaml",
    "spec-reference": r"python -m farm\.docs docs/spec\.md",
    "benchmark": r"python benchmarks/bench_[\w*]+\.py( --[\w-]+( \d+)?)*",
    "session": r"farm (status|report) /renders/\S+( --\w+ \S+)?",
    "jobqueue-script": r"python -c \"from farm\.cluster import make_jobqueue_cluster.*",
    "sketch": r"farm terrain sketch (drawing\.svg --camera cam\.yaml|--camera cam\.yaml drawing\.svg) -o out\.ter( \[.*)?",
}


def of_kind(kind: str) -> list[Shown]:
    return [s for s in ALL if classify(s) == kind]


def _ids(shown: Shown) -> str:
    return f"{shown.doc}:{shown.line}"


def test_the_docs_show_commands_and_each_is_checked():
    assert len(ALL) > 100 and {s.doc for s in ALL} >= {"README.md", "docs/farm.md", "docs/farm-visibility.md"}
    unchecked = [str(s) for s in ALL if not classify(s)]
    assert not unchecked, "commands the docs show that no test runs (add them to RUNS):\n" + "\n".join(unchecked)
    for kind in RUNS:
        assert of_kind(kind), f"no doc shows a {kind} command any more: drop it from RUNS"


# --- covered by the tests next to the code --------------------------------------------------------

def _load_test_module(path: str):
    spec = importlib.util.spec_from_file_location(f"_docs_{Path(path).stem}", ROOT / path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_commands_covered_elsewhere_are_in_those_tests_lists():
    """tests/tgs/test_docs.py, tests/farm/test_stitch_cli.py and tests/terrain/test_package.py run these."""
    tgs = set(_load_test_module("tests/tgs/test_docs.py").COMMANDS)
    stitch = {line for _, line in _load_test_module("tests/farm/test_stitch_cli.py")._doc_commands()}
    terrain = set(_load_test_module("tests/terrain/test_package.py").doc_commands())
    expand = lambda c: " ".join(re.sub(r"\[([^\]]*)\]", r"\1", c).split())  # noqa: E731 (optional parts given)
    missing = [str(s) for s in ALL if (classify(s) == "covered:tgs" and s.command not in tgs)
               or (classify(s) == "covered:stitch" and expand(s.command) not in stitch)
               or (classify(s) == "covered:terrain" and s.command not in terrain)]
    assert not missing, missing
    assert of_kind("covered:tgs") and of_kind("covered:stitch") and of_kind("covered:terrain")


# --- synopses: the command exists and takes the options shown -------------------------------------

def _click_command(words: list[str]):
    import click

    from farm.cli import cli

    node, i = cli, 1
    while isinstance(node, click.Group) and i < len(words) and words[i] in node.commands:
        node, i = node.commands[words[i]], i + 1
    return node, i


@pytest.mark.parametrize("shown", of_kind("synopsis"), ids=_ids)
def test_every_synopsis_names_a_real_command_and_its_options(shown):
    text = _synopsis_text(shown.command)
    words = text.split()
    options = [w.split("=")[0] for w in re.findall(r"(?<![\w-])-{1,2}[A-Za-z][\w-]*", text)]
    choices = [alt for group in re.findall(r"\{([^}]*\|[^}]*)\}", text) for alt in group.split("|")]
    if words[0] == "farm":
        import click

        command, i = _click_command(words)
        assert i == len(words) or not words[i][0].islower() or not isinstance(command, click.Group) \
            or words[i] in ("…", "..."), f"{shown}: no farm command {' '.join(words[:i + 1])!r}"
        known = {o for p in command.params for o in p.opts + p.secondary_opts}
        helptext = command.get_help(click.Context(command, info_name=" ".join(words[:i])))
    elif words[0] == "tgs_interp":
        from tgs.cli import build_parser

        parser = build_parser()
        known, helptext = set(parser._option_string_actions), parser.format_help()
    else:  # python benchmarks/…: options from its --help
        assert words[0] == "python" and (ROOT / words[1]).is_file(), shown
        helptext = _benchmark_help(Path(words[1]).name)[1]
        known = set(re.findall(r"-{1,2}[A-Za-z][\w-]*", helptext))
    unknown = [o for o in options if o not in known]
    assert not unknown, f"{shown}: {words[0]} does not take {unknown}"
    assert all(c in helptext for c in choices), f"{shown}: {choices} not all in the help"


# --- Terragen's command lines ----------------------------------------------------------------------

@pytest.mark.parametrize("shown", of_kind("terragen"), ids=_ids)
def test_terragen_command_lines_are_the_adapters_templates(shown):
    from farm.renderers.terragen import TEMPLATES

    words = shown.command.split()
    template = next(t for t in TEMPLATES.values() if t[0] == words[0])
    assert len(words) == len(template), (words, template)
    for word, expected in zip(words, template):
        assert word == expected or re.fullmatch(r"\{\w+\}", expected), f"{shown}: {word!r} where the adapter passes {expected!r}"


# --- pip and pytest lines -------------------------------------------------------------------------

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


@pytest.mark.parametrize("shown", of_kind("pip"), ids=_ids)
def test_pip_lines_name_this_project_and_extras_it_has(shown):
    words = shlex.split(shown.command)
    assert words[:2] == ["pip", "install"]
    target = words[-1]
    assert target.split("[")[0] in (".", "-e", PYPROJECT["project"]["name"]), shown
    extras = _pip_extras(target)
    missing = [e for e in extras if e not in PYPROJECT["project"]["optional-dependencies"]]
    assert not missing, f"{shown}: pyproject.toml has no extra {missing}"


def test_the_readme_test_command_is_what_ci_runs():
    readme = [s.command for s in ALL if s.doc == "README.md" and classify(s) in ("pip", "pytest")]
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.lstrip().startswith("#")]
    assert "pytest" in readme and ci[-1] == "pytest", (readme, ci[-1])
    assert "pip install -e '.[test]'" in readme
    assert any(line.endswith("-e '.[test]'") for line in ci), ci
    assert '-m "not slow"' in PYPROJECT["tool"]["pytest"]["ini_options"]["addopts"]  # "the slow ones are left out"


@pytest.mark.parametrize("shown", [s for s in of_kind("pytest") if s.doc != "README.md"], ids=_ids)
def test_other_pytest_lines_collect_the_tests_they_name(shown):
    """``pytest -m slow tests/terrain/test_reduction.py``: the selection holds tests (collected, not run)."""
    words = shlex.split(shown.command)
    out = _run([sys.executable, "-m", *words, "--collect-only", "-q", "-p", "no:cacheprovider"], ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(r"^\d+(/\d+)? tests? (collected|selected)", out.stdout, re.M), out.stdout


# --- running commands -----------------------------------------------------------------------------

def _run(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200"}
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def _shell(command: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """A shown command as the user types it (the console scripts are on the PATH of this interpreter)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run(command, shell=True, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env, executable="/bin/bash")


def _farm(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """A shown ``farm`` command in this process (click's CliRunner), for the quick read-only ones."""
    from click.testing import CliRunner

    from farm.cli import cli

    words = shlex.split(command)
    assert words[0] == "farm", command
    here = os.getcwd()
    os.chdir(cwd)
    try:
        res = CliRunner().invoke(cli, words[1:])
    finally:
        os.chdir(here)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return subprocess.CompletedProcess(words, res.exit_code, res.stdout, res.stderr)


def _workdir(tmp: Path) -> Path:
    """A folder laid out as a clone for the commands: examples/ copied, the shipped terrain fixture."""
    shutil.copytree(ROOT / "examples", tmp / "examples")
    (tmp / "tests" / "data").mkdir(parents=True)
    shutil.copy(ROOT / "tests" / "data" / "sunset.ter", tmp / "tests" / "data")
    return tmp


@pytest.mark.parametrize("shown", of_kind("spec-reference"), ids=_ids)
def test_the_spec_reference_command_writes_the_committed_reference(shown, tmp_path):
    (tmp_path / "docs").mkdir()
    out = _shell(shown.command, tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "docs" / "spec.md").read_text() == (ROOT / "docs" / "spec.md").read_text()


@pytest.mark.parametrize("shown", of_kind("benchmark"), ids=_ids)
def test_every_benchmark_named_starts(shown):
    """Reduction: each benchmark runs for minutes, so it is started with --help (imports, options)."""
    words = shown.command.split()
    scripts = sorted(ROOT.glob(words[1]))
    assert scripts, shown
    for script in scripts:
        code, helptext, err = _benchmark_help(script.name)
        assert code == 0 and "usage:" in helptext, f"{script}: {err}"
        for option in words[2:]:
            if option.startswith("-"):
                assert option in helptext, f"{shown}: {script.name} has no {option}"


@functools.cache
def _benchmark_help(name: str) -> tuple[int, str, str]:
    out = _run([sys.executable, str(ROOT / "benchmarks" / name), "--help"], ROOT, timeout=120)
    return out.returncode, out.stdout, out.stderr


# --- farm run on the shipped examples -------------------------------------------------------------

#: The one reduction of the examples for the default suite: fewer frames, smaller images.
REDUCED = {
    "dome": {"frames": "0-1", "view": {"fisheye": {"size": 96, "face_size": 48, "aperture": 180, "tilt": 60,
                                                   "keep_faces": False}}},
    "jacksboro": {"frames": "0-1", "view": {"mono": {"width": 96, "height": 54}}},
}


def _reduce(spec: Path) -> None:
    data = yaml.safe_load(spec.read_text(encoding="utf-8"))
    data.update(REDUCED[spec.stem])
    spec.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def _example(shown_name: str) -> Shown:
    return next(s for s in of_kind("example") if s.command == f"farm run examples/{shown_name}.yaml")


def _check_frames(work: Path, name: str, frames: range, size: tuple[int, int]) -> None:
    from projections import read_image

    spec = yaml.safe_load((work / "examples" / f"{name}.yaml").read_text())
    out = work / "renders" / name  # `output: ../renders/NAME`, relative to the spec
    ext = spec["render"]["format"]
    for f in frames:
        image = read_image(str(out / f"{name}.{f:04d}.{ext}"))
        assert image.pixels.shape[:2] == size, (name, f, image.pixels.shape)
        assert image.pixels[..., :3].max() > image.pixels[..., :3].min()
    assert not (out / "views").exists() or not any((out / "views").rglob("*.exr")), "faces left behind"


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """`farm run examples/flight.yaml` as the README shows it, in a folder laid out as a clone."""
    work = _workdir(tmp_path_factory.mktemp("flight"))
    out = _shell(_example("flight").command, work)
    assert out.returncode == 0, out.stdout + out.stderr
    return work, out


def test_readme_first_command_renders_into_renders_flight(flight):
    work, out = flight
    _check_frames(work, "flight", range(48), (270, 480))
    assert re.search(r"49 done of 49 tasks in [\d.]+ s → \S*/renders/flight$", out.stdout.strip()), out.stdout
    again = _shell(_example("flight").command, work)  # "running it again only does what is missing"
    assert again.returncode == 0 and "nothing to do" in again.stdout, again.stdout + again.stderr


def test_farm_verify_lists_a_missing_frame_and_exits_1(flight):
    """docs/farm.md: `farm verify OUTPUT` lists the bad or missing outputs with their frames and exits 1."""
    work, _ = flight
    frame = work / "renders" / "flight" / "flight.0002.png"
    assert _farm("farm verify renders/flight", work).returncode == 0
    kept = frame.read_bytes()
    frame.unlink()
    try:
        out = _farm("farm verify renders/flight", work)
        assert out.returncode == 1 and "flight.0002.png" in out.stdout + out.stderr, out.stdout + out.stderr
        assert "(frames 2)" in out.stdout + out.stderr  # "with their frames"
    finally:
        frame.write_bytes(kept)
    assert _farm("farm verify renders/flight", work).returncode == 0


def test_the_output_directory_holds_what_farm_md_lists(flight):
    """docs/farm.md's table of the output directory, against the flight job's (NAME = flight)."""
    work, _ = flight
    out = work / "renders" / "flight"
    text = (ROOT / "docs" / "farm.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([^`]+)`", text, re.M)
    # not in a finished mono job: faces (dome, stereo only), the lock (while a run drives it), thumbnails
    # (once `farm report` ran); failed tasks' logs are named in the logs/ row's text
    elsewhere = {"views/", ".farm/NAME/lock", ".farm/NAME/thumbs/"}
    assert len(rows) >= 7 and elsewhere <= set(rows), rows
    for row in set(rows) - elsewhere:
        path = out / row.replace("NAME.FFFF.ext", "flight.0000.png").replace("NAME", "flight")
        assert path.exists(), f"docs/farm.md lists {row}; {path} is missing"
    assert (out / "logs" / "render.0000.main.render.log").exists()  # TASK.render.log


@pytest.mark.slow
def test_the_dome_example_runs_as_written(tmp_path):
    """The full spec, unreduced: 12 dome masters of 1024² from 60 faces."""
    work = _workdir(tmp_path)
    out = _shell(_example("dome").command, work)
    assert out.returncode == 0, out.stdout + out.stderr
    _check_frames(work, "dome", range(12), (1024, 1024))


def test_the_dome_example_reduced_assembles_masters_and_deletes_the_faces(tmp_path):
    work = _workdir(tmp_path)
    _reduce(work / "examples" / "dome.yaml")
    out = _shell(_example("dome").command, work)
    assert out.returncode == 0, out.stdout + out.stderr
    _check_frames(work, "dome", range(2), (96, 96))


def test_the_real_place_example_reduced_flies_over_the_reprojected_dem(tmp_path):
    """README: `farm run examples/jacksboro.yaml` — a lon/lat DEM reprojected to UTM, features, tint, contours."""
    import terrain

    work = _workdir(tmp_path)
    _reduce(work / "examples" / "jacksboro.yaml")
    out = _shell(_example("jacksboro").command, work)
    assert out.returncode == 0, out.stdout + out.stderr
    _check_frames(work, "jacksboro", range(2), (54, 96))
    job = work / "renders" / "jacksboro"
    assert (job / "legend.png").is_file()
    hf = terrain.read_heightfield(str(job / "terrain" / "jacksboro.exr"))
    georef = hf.metadata["georef"]
    assert "32616" in georef.crs or "zone 16N" in georef.crs, georef  # the centre, 84.25°W, lies in UTM zone 16
    # 3″ cells at 36.6°N are about 74 m east-west and 93 m north-south: the finer one sets the spacing
    assert 70.0 < hf.spacing < 80.0, hf.spacing


def test_every_example_the_readme_names_exists():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`(\w+)\.yaml`", readme)) | {Path(s.command.split()[-1]).stem for s in of_kind("example")}
    assert named >= {"flight", "dome", "stereo", "panorama", "drift"}
    assert all((ROOT / "examples" / f"{n}.yaml").is_file() for n in named), named


# --- the README's spec and its promises -----------------------------------------------------------

def _readme_spec() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.search(r"```yaml\n(.*?)```", readme, re.S).group(1)


def test_the_readme_spec_validates_and_plans(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    (tmp_path / "examples").mkdir()
    spec = tmp_path / "examples" / "flight.yaml"
    spec.write_text(_readme_spec(), encoding="utf-8")
    res = CliRunner().invoke(cli, ["validate", str(spec)])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(cli, ["plan", str(spec), "--json"])
    assert res.exit_code == 0, res.output
    assert '"render"' in res.output and "flight.0047.png" in res.output


def test_validate_reports_every_problem_at_once_with_its_line(tmp_path):
    """README: `farm validate SPEC` prints every problem with its YAML path and line; exit 2 if any."""
    from click.testing import CliRunner

    from farm.cli import cli

    text = (_readme_spec().replace("size: 257", "size: -3").replace("samples: 1", "samples: 0\n  sun_elevaton: 20")
            .replace("width: 480", "width: wide"))
    spec = tmp_path / "bad.yaml"
    spec.write_text(text, encoding="utf-8")
    lines = text.splitlines()
    res = CliRunner().invoke(cli, ["validate", str(spec)])
    assert res.exit_code == 2, res.output
    for needle, path in [("size: -3", "terrain.fbm.size"), ("samples: 0", "render.samples"),
                         ("sun_elevaton", "sun_elevaton"), ("width: wide", "view.mono.width")]:
        line = next(i for i, t in enumerate(lines, 1) if needle in t)
        assert re.search(rf"{re.escape(path)}.*bad\.yaml:{line}\)", res.output), (path, line, res.output)
    assert "Traceback" not in res.output


# --- docs/farm.md: the SLURM example and the job script command -----------------------------------

def _farm_md_spec(root: Path) -> Path:
    """docs/farm.md's SLURM spec, with /scratch/ moved under `root` and its two input files made there."""
    text = re.search(r"```yaml\n(.*?)```", (ROOT / "docs" / "farm.md").read_text(encoding="utf-8"), re.S).group(1)
    data = yaml.safe_load(text)
    terrain = root / data["terrain"]["file"]["path"].lstrip("/")
    terrain.parent.mkdir(parents=True)
    shutil.copy(ROOT / "tests" / "data" / "sunset.ter", terrain)
    tgs = root / data["camera"]["tgs"].lstrip("/")
    tweens = data["camera"]["tweens"]
    keys = -(-len(_frames(data["frames"])) // (tweens + 1)) + 1  # enough keyframes for the frame range
    tgs.write_bytes(b'InitAnim "flight", 1\r\n' + b"".join(
        b"CamPos %d, %d, 40\r\nCamH 30\r\nFRend\r\n" % (20 + i % 200, 20 + i // 200) for i in range(keys)))
    spec = root / "job.yaml"
    spec.write_text(text.replace("/scratch/", f"{root}/scratch/"), encoding="utf-8")
    return spec


def _frames(text) -> list[int]:
    from jobs.frames import parse_frames

    return list(parse_frames(str(text)))


def test_the_slurm_example_validates(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    res = CliRunner().invoke(cli, ["validate", str(_farm_md_spec(tmp_path))])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("shown", of_kind("jobqueue-script"), ids=_ids)
def test_the_jobqueue_script_command_prints_an_sbatch_script(shown, tmp_path):
    pytest.importorskip("dask_jobqueue")
    _farm_md_spec(tmp_path)
    out = _shell(shown.command, tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("#!") and "#SBATCH" in out.stdout and "-p render" in out.stdout, out.stdout
    assert "#SBATCH -A dome" in out.stdout and "04:00:00" in out.stdout


# --- docs/farm-visibility.md's sessions, on a real job --------------------------------------------

def _shape(line: str) -> str:
    """A printed line as a pattern: its text, any number where it has a number."""
    return r"\d+(\.\d+)?".join(re.escape(part) for part in re.split(r"\d+(?:\.\d+)?", line))


def _label(line: str) -> str:
    return line.split()[0] if line.strip() else ""


@pytest.fixture(scope="module")
def renders(flight, tmp_path_factory):
    """/renders/NAME of the sample sessions → real job folders: flight (run above, also standing in for the
    sessions' "tiny"), and "two": a copy of it holding a second job's state folder beside its own."""
    work, _ = flight
    root = tmp_path_factory.mktemp("renders")
    (root / "flight").symlink_to(work / "renders" / "flight")
    (root / "tiny").symlink_to(work / "renders" / "flight")
    shutil.copytree(work / "renders" / "flight", root / "two")
    shutil.copytree(root / "two" / ".farm" / "flight", root / "two" / ".farm" / "stitch-0a1b2c3d")
    return root


@pytest.mark.parametrize("shown", of_kind("session"), ids=_ids)
def test_the_sample_sessions_run_and_print_what_the_doc_shows(shown, renders):
    command = shown.command.replace("/renders/", f"{renders}/")
    out = _farm(command, renders)
    printed = (out.stdout + out.stderr).splitlines()
    doc = [line.replace("/renders/", f"{renders}/") for line in shown.output if line.strip()]
    if not doc:  # the doc shows no output: the command succeeds
        assert out.returncode == 0, printed
    elif doc[0].startswith("error:"):
        assert out.returncode == 2 and printed == doc, (printed, doc)
    elif shown.command.startswith("farm report"):
        assert out.returncode == 0
        pattern = _shape(doc[0]).replace("failure", "failures?")
        assert re.fullmatch(pattern, printed[0]), (printed, doc)
    elif "--task" in shown.command:
        assert out.returncode == 0
        story = r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d  run \d+  \w+ .*"
        assert all(re.fullmatch(story, line) for line in doc[1:]), "the doc's own lines"
        head = _shape(doc[0]).replace("done", r"\w+").replace("attempts", "attempts?").replace("completion", "completions?")
        assert re.fullmatch(head, printed[0]) and all(re.fullmatch(story, line) for line in printed[1:]), printed
    else:  # farm status: the same labelled lines (a failure adds "failed" and its "log:" line)
        assert out.returncode == 0
        # "job NAME  PATH  (.farm/NAME)", NAME being the job that stands in for the doc's
        shown_name, actual_name = doc[0].split()[1], printed[0].split()[1]
        assert printed[0] == doc[0].replace(f"job {shown_name} ", f"job {actual_name} ").replace(
            f"(.farm/{shown_name})", f"(.farm/{actual_name})"), (printed[0], doc[0])
        labels, shown_labels = [_label(line) for line in printed], [_label(line) for line in doc]
        assert [lb for lb in shown_labels if lb in labels] == labels, (labels, shown_labels)
        assert set(shown_labels) - set(labels) <= {"failed", "log:"}, (labels, shown_labels)


# --- docs/terrain-morph-sketch.md: sketching from the command line --------------------------------

_DRAWING = """<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
     viewBox="0 0 640 360" width="640" height="360">
  <g inkscape:groupmode="layer" inkscape:label="Mountains">
    <polyline points="200,205 260,150 330,130 400,160 460,205" fill="none" stroke="black"/>
  </g>
</svg>
"""


def _variants(command: str) -> list[str]:
    """A synopsis with [optional | alternative] parts as the commands it stands for: none, then each
    alternative of the first group with every other group given."""
    groups = re.findall(r"\[([^\]]*)\]", command)
    bare = " ".join(re.sub(r"\[[^\]]*\]", " ", command).split())
    if not groups:
        return [bare]
    rest = " ".join(groups[1:])
    return [bare] + [f"{bare} {alt.strip()} {rest}".strip() for alt in groups[0].split("|")]


@pytest.mark.parametrize("shown", of_kind("sketch"), ids=_ids)
def test_the_sketch_command_runs(shown, tmp_path):
    """drawing.svg: a mountain drawn on an Inkscape layer; cam.yaml: the doc's own job-spec camera;
    in.ter: the shipped sunset.ter."""
    doc = (ROOT / "docs" / "terrain-morph-sketch.md").read_text(encoding="utf-8")
    camera = next(b["terrain"]["sketch"]["camera"] for b in map(yaml.safe_load, re.findall(r"```yaml\n(.*?)```", doc, re.S))
                  if isinstance(b, dict) and "sketch" in b.get("terrain", {}))
    (tmp_path / "cam.yaml").write_text(yaml.safe_dump({"camera": camera}), encoding="utf-8")
    (tmp_path / "drawing.svg").write_text(_DRAWING, encoding="utf-8")
    shutil.copy(ROOT / "tests" / "data" / "sunset.ter", tmp_path / "in.ter")
    from terrain import read_heightfield

    for command in _variants(shown.command):
        (tmp_path / "out.ter").unlink(missing_ok=True)
        out = _shell(command, tmp_path, timeout=300)
        assert out.returncode == 0, f"{command}: {out.stderr}"
        hf = read_heightfield(str(tmp_path / "out.ter"))
        assert hf.heights.max() > hf.heights.min(), command  # a mountain was raised


# --- names and files the docs cite ----------------------------------------------------------------

_PACKAGES = ("farm", "jobs", "projections", "terrain", "tgs", "delivery", "studio")


def _resolves(dotted: str) -> bool:
    import importlib

    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("doc", ["docs/architecture.md", "docs/farm.md", "docs/renderers.md", "README.md"])
def test_every_python_name_the_doc_cites_exists(doc):
    """`farm.state.fold`, `jobs.graph.write_graph(...)`, `farm.renderers.RENDERERS`: each imports."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    names = {m.group(1) for m in re.finditer(r"(?<![\w./-])((?:%s)(?:\.[A-Za-z_]\w*)+)" % "|".join(_PACKAGES), text)}
    names = {n for n in names if not re.search(r"\.(md|py|yaml|exr|png|tgs|ter|jsonl|json|html)$", n)}
    assert len(names) > (10 if doc == "docs/architecture.md" else 0) or doc != "docs/architecture.md", names
    missing = sorted(n for n in names if not _resolves(n))
    assert not missing, f"{doc} cites names that do not exist: {missing}"


#: Modules a worked example tells the reader to create (they do not exist until then).
_TO_BE_WRITTEN = {"terrain/tilt.py", "terrain/formats/npy.py"}
_REPO_DIRS = ("farm/", "jobs/", "projections/", "terrain/", "tgs/", "tests/", "benchmarks/", "examples/", "docs/")


@pytest.mark.parametrize("doc", DOCS + ["docs/make_figures.py"])
def test_the_docs_cite_only_files_a_clone_has(doc):
    """No ``../shared/`` (a clone has none of it); links and repository paths name files that exist."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    assert "../shared" not in text and "/work/" not in text, f"{doc} cites files outside the repository"
    base = (ROOT / doc).parent
    links = [t for t in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text) if "://" not in t]
    missing = [t for t in links if not (base / t).exists()]
    paths = {p for p in re.findall(r"`([\w./*-]+\.(?:py|md|yaml|ter|tgs|jsonl|json|html))`", text)
             if p.startswith(_REPO_DIRS) and p not in _TO_BE_WRITTEN}
    missing += [p for p in paths if not list(ROOT.glob(p))]
    assert not missing, f"{doc} names files the repository does not have: {missing}"


# --- docs/renderers.md's examples -----------------------------------------------------------------

def _blocks(doc: str, lang: str) -> list[str]:
    """The fenced blocks of `doc` in language `lang` ("" for plain ones), in order."""
    out, current, inside = [], [], None
    for line in (ROOT / doc).read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            if inside is None:
                inside, current = line[3:].strip(), []
            else:
                if inside == lang:
                    out.append("\n".join(current) + "\n")
                inside = None
        elif inside is not None:
            current.append(line)
    return out


def test_renderers_python_example_lists_the_names_without_importing_them():
    block = _blocks("docs/renderers.md", "python")[0]
    code = ("import sys\n" + block.replace("list(RENDERERS)", "names = list(RENDERERS)")
            + "\nprint(names, 'farm.renderers.builtin.settings' in sys.modules, 'farm.renderers.terragen' in sys.modules)")
    out = _run([sys.executable, "-c", code], ROOT)
    assert out.returncode == 0, out.stderr
    shown = re.search(r"#\s*(\[[^\]]*\])", block).group(1)
    assert out.stdout.split() == [*shown.split(), "False", "False"], (out.stdout, shown)


def _dome_spec(render: str) -> str:
    return f"""name: job
output: out
frames: 0-1
terrain:
  fbm: {{seed: 1, size: 33, cell: 30, height: 300}}
camera:
  keyframes:
    - {{frame: 0, position: [400, 400, 900], heading: 0, pitch: 0}}
    - {{frame: 1, position: [500, 400, 900], heading: 0, pitch: 0}}
view:
  fisheye: {{size: 64, face_size: 32}}
{render}"""


def test_renderers_passes_example_validates_and_its_refusal_reads_as_shown(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    spec = tmp_path / "job.yaml"
    passes_block = next(b for b in _blocks("docs/renderers.md", "yaml") if "passes:" in b)
    spec.write_text(_dome_spec(passes_block), encoding="utf-8")
    res = CliRunner().invoke(cli, ["validate", str(spec)])
    assert res.exit_code == 0, res.output
    shown = next(b for b in _blocks("docs/renderers.md", "") if b.startswith("render.passes:")).strip()
    bad = _dome_spec("render:\n  format: png\n  passes: [rgb, depth]\n")
    assert bad.splitlines()[13] == "  passes: [rgb, depth]"  # line 14, as the doc shows
    spec.write_text(bad, encoding="utf-8")
    res = CliRunner().invoke(cli, ["validate", str(spec)])
    assert res.exit_code == 2
    assert shown.replace("(job.yaml:14)", f"({spec}:14)") in res.output.splitlines(), res.output


def test_renderers_drawing_example_is_the_jacksboro_examples():
    """docs/renderers.md's styles-and-overlays block is what examples/jacksboro.yaml renders with."""
    shown = yaml.safe_load(next(b for b in _blocks("docs/renderers.md", "yaml") if "overlays:" in b))["render"]
    example = yaml.safe_load((ROOT / "examples" / "jacksboro.yaml").read_text(encoding="utf-8"))["render"]
    assert shown["style"] == example["style"]
    (overlay,) = shown["overlays"]
    (used,) = example["overlays"]
    assert overlay["path"] == used["path"] and overlay["style"].items() <= {**used["style"], "colours": overlay["style"]["colours"]}.items()
    assert overlay["style"]["colours"].items() <= used["style"]["colours"].items()


def test_make_figures_draws_the_conventions_figure(tmp_path):
    (tmp_path / "docs").mkdir()
    shutil.copy(ROOT / "docs" / "make_figures.py", tmp_path / "docs")
    out = _run([sys.executable, "docs/make_figures.py"], tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    from projections import read_image

    assert read_image(str(tmp_path / "docs" / "images" / "conventions.png")).pixels.shape[0] > 100


def _spec_reference() -> dict[tuple[str, str], str]:
    """(section, key) → default, from docs/spec.md (generated from the spec dataclasses, tested equal to them)."""
    table: dict[tuple[str, str], str] = {}
    section = ""
    for line in (ROOT / "docs" / "spec.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"#{2,4} `([^`]+)`", line)
        if m:
            section = m.group(1)
        m = re.match(r"\| `(\w+)` \| [^|]* \| `([^`]*)` \|", line)
        if m:
            table[(section, m.group(1))] = m.group(2)
            if section.startswith("engine: "):  # an engine's settings are keys of render: itself
                table.setdefault(("render", m.group(1)), m.group(2))
        elif section == "render" and not line.startswith(("#", "|")):  # engine, format, passes: in its prose
            table.update({("render", k): "" for k in re.findall(r"`(\w+)` (?:picks|is one of|lists)", line)})
    return table


@pytest.mark.parametrize("doc", ["README.md", "docs/farm.md", "docs/renderers.md"])
def test_spec_keys_the_doc_names_exist_with_the_defaults_it_says(doc):
    """`execution.retries` (default 2), `cluster.local.workers`, `render.engine`: keys of the spec reference."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    table = _spec_reference()
    cited = re.findall(r"`((?:execution|cluster|render)(?:\.\w+)+)`(?: \(default ([^)]+)\))?", text)
    for path, default in cited:
        section, key = path.rsplit(".", 1)
        assert (section, key) in table, f"{doc}: `{path}` is not a key of the spec (docs/spec.md)"
        if default:
            assert table[(section, key)] == default, f"{doc}: `{path}` defaults to {table[(section, key)]}"


# --- the README's other promises ------------------------------------------------------------------

def test_the_readme_spec_comments_name_what_exists(tmp_path):
    """The alternatives its comments offer: frame-range forms, a terrain file, rigs, engines, formats, clusters."""
    from click.testing import CliRunner

    from farm.cli import cli
    from farm.renderers import RENDERERS
    from projections import RIGS
    from projections.image_formats import OUTPUT_FORMATS

    text = _readme_spec()
    comment = {m.group(1): m.group(2) for m in re.finditer(r"^\s*#?\s*(\w+):.*?#\s*(.*)$", text, re.M)}
    assert [len(_frames(f.strip())) for f in comment["frames"].split(", ", 2)] == [48, 26, 6]
    assert set(re.findall(r"\w+", comment["mono"])) <= set(RIGS)
    assert re.fullmatch(r"or (\w+)", comment["engine"])[1] in RENDERERS
    assert set(re.findall(r"\w+", comment["format"])) <= set(OUTPUT_FORMATS)
    table = _spec_reference()
    assert ("cluster", "address") in table and ("cluster", "jobqueue") in table
    systems = next(line for line in (ROOT / "docs" / "spec.md").read_text(encoding="utf-8").splitlines()
                   if line.startswith("| `system` |"))
    assert "'slurm'" in systems, systems
    # `# or file: {path: sunset.ter}`, with the shipped sunset.ter beside the spec
    file_terrain = re.search(r"or (file: \{path: sunset\.ter\})", comment["fbm"])[1]
    shutil.copy(ROOT / "tests" / "data" / "sunset.ter", tmp_path / "sunset.ter")
    spec = tmp_path / "flight.yaml"
    spec.write_text(re.sub(r"fbm: \{[^}]*\}", file_terrain, text, count=1), encoding="utf-8")
    res = CliRunner().invoke(cli, ["validate", str(spec)])
    assert res.exit_code == 0, res.output


def test_the_examples_are_what_the_readme_says():
    """dome: five cube faces per frame into a 1024² fisheye; stereo: off-axis pairs; panorama: equirect from a
    Terragen script; drift: a terrain morph; flight: a short animation."""
    from farm import plan_spec

    def spec_graph(name):
        return plan_spec(ROOT / "examples" / f"{name}.yaml")

    spec, graph = spec_graph("dome")
    assert graph.counts()["render"] == 5 * len(spec.frames) and graph.counts()["assemble"] == len(spec.frames)
    assert type(spec.view.rig).__name__ == "FisheyeRig" and spec.view.rig.size == 1024
    spec, _ = spec_graph("stereo")
    assert type(spec.view.rig).__name__ == "StereoRig" and spec.view.rig.method == "offaxis"
    spec, _ = spec_graph("panorama")
    assert type(spec.view.rig).__name__ == "EquirectRig" and str(spec.camera.tgs).endswith(".tgs")
    spec, _ = spec_graph("drift")
    assert type(spec.terrain.source).__name__.lower().startswith("morph")


def test_farm_visibility_python_examples_run_on_a_real_job(flight):
    """Its two Python examples, in the folder holding renders/flight (which stands in for "tiny" as above)."""
    work, _ = flight
    blocks = _blocks("docs/farm-visibility.md", "python")
    assert len(blocks) == 2
    for block in blocks:
        out = _run([sys.executable, "-c", block.replace("tiny", "flight")], work)
        assert out.returncode == 0, f"{block}\n{out.stderr}"
        assert out.stdout.strip(), block


def test_renderers_md_states_the_interfaces_as_they_are():
    """The request's signature, the error tree, the Terragen templates and the settings the text names."""
    import dataclasses
    import inspect

    from farm.renderers import RENDERERS, RendererNotFound, RenderError, RenderRequest, RenderTimeout
    from farm.renderers.terragen import TEMPLATES

    text = (ROOT / "docs" / "renderers.md").read_text(encoding="utf-8")
    shown = re.search(r"`RenderRequest\(([^)]*)\)`", text).group(1)
    actual = ", ".join(p.name if p.default is inspect.Parameter.empty else f"{p.name}={p.default}"
                       for p in inspect.signature(RenderRequest).parameters.values())
    assert shown == actual
    assert issubclass(RenderTimeout, RenderError) and issubclass(RendererNotFound, RenderError)
    assert RenderTimeout("t").retryable
    for name, command in re.findall(r"^\| `(\w+)` \| `([^`]+)` \|$", text, re.M):
        assert tuple(command.split()) == TEMPLATES[name], name
    assert len(re.findall(r"^\| `(\w+)` \| `([^`]+)` \|$", text, re.M)) == len(TEMPLATES)
    settings = {f.name for engine in RENDERERS for f in dataclasses.fields(RENDERERS[engine])}
    named = set(re.findall(r"`(\w+)`(?::| \(| setting|, )", text)) & settings
    cited = set(re.findall(r"`(\w+(?:_\w+)+)`", text))  # snake_case words in code: settings or functions
    unknown = sorted(c for c in cited - settings if not any(hasattr(m, c) for m in _renderer_modules()))
    assert named and not unknown, f"renderers.md names settings or functions that do not exist: {unknown}"


def _renderer_modules():
    import importlib

    names = ("farm.renderers", "farm.renderers.terragen", "farm.renderers.builtin", "farm.renderers.builtin.settings",
             "farm.renderers.builtin.sunmap", "projections", "projections.imageio", "projections.image_formats",
             "farm.verify", "tgs", "terrain")
    return [importlib.import_module(n) for n in names]


def _imports(package: str) -> dict[str, set[str]]:
    """module path → the top-level names it imports (absolute imports only; relative ones stay inside)."""
    import ast

    out = {}
    for path in (ROOT / package).rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
        out[str(path.relative_to(ROOT))] = names
    return out


def test_architecture_md_rooms_import_as_it_says():
    """"Nothing below `farm` imports `farm`"; `projections.imageio` is the only module that opens images."""
    below = {m: names for p in ("jobs", "projections", "terrain", "tgs", "delivery") for m, names in _imports(p).items()}
    offenders = sorted(m for m, names in below.items() if any(n == "farm" or n.startswith("farm.") for n in names))
    assert not offenders, f"import farm from below it: {offenders}"
    table = re.findall(r"^\| `(\w+)` \|[^|]*\|([^|]*)\|$", (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8"), re.M)
    allowed = {pkg: set(re.findall(r"`(\w+)`", may)) & set(_PACKAGES) | {pkg} for pkg, may in table}
    assert set(allowed) == set(_PACKAGES), allowed
    wrong = sorted(f"{m} imports {n}" for m, names in below.items() for n in names
                   if n.split(".")[0] in _PACKAGES and n.split(".")[0] not in allowed[m.split("/")[0]])
    assert not wrong, wrong
    everything = {**below, **_imports("farm"), **_imports("studio")}
    images = sorted(m for m, names in everything.items() if {"OpenImageIO", "OpenEXR", "PIL"} & {n.split(".")[0] for n in names})
    assert images == ["projections/imageio.py"], images


def test_status_json_has_the_keys_farm_visibility_lists(renders):
    import json

    text = (ROOT / "docs" / "farm-visibility.md").read_text(encoding="utf-8")
    para = text[text.index("`farm status OUTPUT --json` prints"):text.index("`--tasks` adds")]
    listed = set(re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", para)))
    assert len(listed) > 20, listed
    out = _farm(f"farm status {renders}/flight --json", renders)
    assert out.returncode == 0, out.stderr
    missing = listed - set(json.loads(out.stdout))
    assert not missing, f"farm status --json has no {sorted(missing)}"
    with_tasks = json.loads(_farm(f"farm status {renders}/flight --json --tasks", renders).stdout)
    assert {"tasks", "executions"} <= set(with_tasks)
    assert _farm(f"farm status {renders}/nothing-here", renders).returncode == 2  # "2 when OUTPUT does not exist"


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.yaml")), ids=lambda p: p.name)
def test_each_example_names_the_files_it_renders(path):
    """The header comment of every example (`farm run examples/X.yaml → renders/X/X.0000.png …`) is its plan."""
    from farm import plan_spec

    m = re.search(r"^#\s+(farm run examples/\S+)\s+→ renders/(\w+)/(.*)$", path.read_text(encoding="utf-8"), re.M)
    assert m and m.group(1) == f"farm run examples/{path.name}", path
    spec, graph = plan_spec(path)
    assert Path(spec.output) == (ROOT / "renders" / m.group(2)).resolve() and m.group(2) == spec.name
    finals = {o for t in graph.tasks if not t.intermediate for o in t.outputs}
    named = re.findall(r"[\w.]+\.(?:png|exr|tif)", m.group(3))
    assert named and set(named) <= finals, (named, sorted(finals)[:4])


def test_architecture_md_picture_names_registered_entries():
    """"terrain.SOURCES: fbm, file, morph, sketch …": each name listed after a registry is one of its entries."""
    import importlib

    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    found = re.findall(r"\(((?:\w+\.)+[A-Z_]+): ([\w, ]+)", text)
    assert len(found) >= 3, found
    for registry, names in found:
        module, attr = registry.rsplit(".", 1)
        table = getattr(importlib.import_module(module), attr)
        listed = [n for n in re.split(r",\s*", names.strip()) if n and " " not in n]
        assert listed and set(listed) <= set(table), (registry, listed, list(table))
