"""Every tgs_interp command and Python example in docs/tgs.md runs as written, on the doc's own flight.tgs
and the sample scripts, in a fresh folder each."""
from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tgs.cli import build_parser, main

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "tgs.md"
SAMPLES = Path(__file__).resolve().parent / "data"
TEXT = DOC.read_text(encoding="utf-8")


def doc_scripts() -> dict[str, str]:
    """The ```tgs blocks whose first line is ``; <name>.tgs``: the scripts the examples use."""
    out = {}
    for block in re.findall(r"^```tgs\n(.*?)^```", TEXT, flags=re.S | re.M):
        first = block.splitlines()[0]
        m = re.fullmatch(r";\s*(\S+\.tgs)", first.strip())
        if m:
            out[m[1]] = block
    return out


def doc_commands() -> list[str]:
    """Every ``tgs_interp ...`` in inline code or an indented code line (not the usage synopsis)."""
    inline = re.findall(r"`(tgs_interp\s[^`]+)`", TEXT)
    indented = re.findall(r"^    (tgs_interp\s.+)$", TEXT, flags=re.M)
    seen, out = set(), []
    for c in inline + indented:
        c = c.strip()
        if "[options]" in c or c in seen:
            continue
        seen.add(c)
        out.append(c)
    return out


COMMANDS = doc_commands()


def inputs(d: Path) -> None:
    for name, text in doc_scripts().items():
        (d / name).write_bytes(text.replace("\n", "\r\n").encode())
    for p in SAMPLES.glob("*.tgs"):
        shutil.copy(p, d / p.name)


def test_the_doc_has_its_examples_and_script():
    assert "flight.tgs" in doc_scripts()
    assert len(COMMANDS) >= 15 and all(c.endswith(".tgs") for c in COMMANDS), COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_every_tgs_interp_example_runs(command, tmp_path, monkeypatch, capsys):
    inputs(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(command)[1:]
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 0, f"{command}: {err}"
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name in before} == before  # inputs untouched
    args = build_parser().parse_args(argv)
    outdir = tmp_path / args.outdir
    stem = Path(args.tgsfile).name[:-4]
    side = json.loads((outdir / f"{stem}.views.json").read_text())
    scripts = {im["script"] for im in side["images"]}
    written = {p.name for p in outdir.iterdir()} - set(before)
    assert written == scripts | {f"{stem}.views.json"}, command


def test_an_example_runs_as_a_real_command(tmp_path):
    inputs(tmp_path)
    exe = shutil.which("tgs_interp")
    cmd = shlex.split(COMMANDS[0])
    argv = ([exe] if exe else [sys.executable, "-m", "tgs.cli"]) + cmd[1:]
    r = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "flight.interp.tgs").exists() and (tmp_path / "flight.views.json").exists()


def test_python_examples_run(tmp_path, monkeypatch, capsys):
    inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"^```python\n(.*?)^```", TEXT, flags=re.S | re.M)
    assert len(blocks) >= 2
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), {})
    assert (tmp_path / "copy.tgs").exists() and (tmp_path / "aimed.tgs").exists()
