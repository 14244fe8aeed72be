"""A tgs_interp run writes all its files or none: modes, rollback on a failed write, old files restored."""
from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from projections.files import stale_temporaries
from tgs.cli import main
from tgs.errors import TgsWriteError
from tgs.outputs import write_all

FLIGHT = 'InitAnim "flight", 1\r\nCamPos 10 20 5\r\nCamH 90\r\nFRend\r\nCamPos 30 20 5\r\nFRend\r\n'


def run(args, capsys):
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.err


@pytest.fixture
def flight(tmp_path):
    p = tmp_path / "flight.tgs"
    p.write_bytes(FLIGHT.encode())
    return p


def snapshot(d: Path) -> dict[str, tuple[bytes, int]]:
    return {p.name: (p.read_bytes(), stat.S_IMODE(p.stat().st_mode)) for p in sorted(d.iterdir()) if p.is_file()}


@pytest.mark.parametrize("umask", [0o022, 0o002])
def test_outputs_get_the_usual_mode(flight, tmp_path, capsys, umask):
    old = os.umask(umask)
    try:
        code, se = run([flight, "-n", 1, "-s", 1, "-f", 2, "-o", tmp_path / "o"], capsys)
    finally:
        os.umask(old)
    assert code == 0, se
    modes = {name: mode for name, (_, mode) in snapshot(tmp_path / "o").items()}
    assert modes == {n: 0o666 & ~umask for n in ("flight.L.tgs", "flight.R.tgs", "flight.views.json")}


def test_a_failed_write_leaves_no_new_file(flight, tmp_path, capsys):
    out = tmp_path / "o"
    (out / "flight.R.tgs").mkdir(parents=True)  # the second script cannot be written
    code, se = run([flight, "-n", 1, "-s", 1, "-f", 2, "-o", out], capsys)
    assert code == 2 and se.strip().startswith(f"{out / 'flight.R.tgs'}: cannot write") and "Traceback" not in se
    assert "nothing of this run was kept" in se
    assert sorted(p.name for p in out.iterdir()) == ["flight.R.tgs"]  # flight.L.tgs was removed again
    assert stale_temporaries(tmp_path) == []


def test_a_failed_rerun_restores_the_earlier_outputs(flight, tmp_path, capsys):
    out = tmp_path / "o"
    code, se = run([flight, "-n", 1, "-s", 1, "-f", 2, "-o", out], capsys)
    assert code == 0, se
    os.chmod(out / "flight.L.tgs", 0o600)
    before = snapshot(out)
    # the sidecar is written last: block it, so both new scripts are written before the failure
    (out / "flight.views.json").unlink()
    (out / "flight.views.json").mkdir()
    before.pop("flight.views.json")
    code, se = run([flight, "-n", 5, "-s", 2, "-f", 2, "-o", out], capsys)
    assert code == 2 and str(out / "flight.views.json") in se
    assert snapshot(out) == before  # old bytes and old modes, no new script beside a stale sidecar
    assert stale_temporaries(tmp_path) == []


def test_write_all_removes_the_folders_it_made(tmp_path):
    a = tmp_path / "new" / "deeper" / "a.txt"
    with pytest.raises(TgsWriteError) as e:
        write_all({a: ("a", "\n"), a / "b.txt": ("b", "\n")})  # a.txt is a file, not a folder
    assert e.value.file == str(a / "b.txt")
    assert list(tmp_path.iterdir()) == []
    assert write_all({a: ("x\ny", "\r\n")}) == [str(a)]
    assert a.read_bytes() == b"x\r\ny"

