"""docs/studio.md's walkthrough, run: start `farm studio` as the doc shows, sketch a valley and plan a flight
through the page's API, export, rebuild the terrain with the doc's `farm terrain sketch` line (to the bit)
and `farm run` the exported spec.

Reductions, here only: the doc's placeholders are filled in as its prose does (SEED 7, DIR valley in a
temporary folder, NAME valley, OUT valley-replayed); `farm studio` gets ``--no-browser --size 97 --view 320x180``
(no browser in a test; a smaller grid and view), and the exported spec a 64×36 mono view over four frames.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "studio.md").read_text(encoding="utf-8")


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "PATH": f"{Path(sys.executable).parent}{os.pathsep}"
                                                           f"{os.environ.get('PATH', '')}"}


def _shown(prefix: str) -> str:
    """The doc's command line that starts with ``prefix`` (a ``$`` prompt and continued lines joined)."""
    lines = DOC.splitlines()
    for i, line in enumerate(lines):
        text = line.strip().removeprefix("$ ")
        if text.startswith(prefix):
            while i + 1 < len(lines) and lines[i + 1].startswith(" ") and lines[i + 1].strip().startswith("["):
                i += 1
                text += " " + lines[i].strip()
            return text
    raise AssertionError(f"docs/studio.md shows no command starting {prefix!r}")


def _inline(prefix: str) -> str:
    m = re.search(rf"`({re.escape(prefix)}[^`]*)`", DOC)
    assert m, prefix
    return m.group(1)


def _call(base: str, token: str, path: str, body: dict | None = None) -> dict:
    req = urllib.request.Request(base + path, json.dumps(body).encode() if body is not None else None,
                                 {"Content-Type": "application/json", "X-Studio-Token": token})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def test_the_walkthrough_runs(tmp_path):
    from terrain.formats import read_heightfield

    folder = tmp_path / "valley"
    start = _shown("farm studio --fbm")
    assert "here\nSEED is 7 and DIR is `valley`" in DOC and "fBm seed 7" in DOC  # the values the sample output shows
    start = start.replace("SEED", "7").replace("DIR", "valley")  # run in tmp_path: the folder is tmp_path/valley
    proc = subprocess.Popen(shlex.split(start) + ["--no-browser", "--size", "97", "--view", "320x180"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        assert "fBm seed 7" in proc.stdout.readline()
        base, token = proc.stdout.readline().strip().split("/?token=")
        # 2. a valley: a concave stroke that dips below the ground
        done = _call(base, token, "/api/stroke", {"mode": "valley",
                                                  "points": [[40, 140], [100, 165], [160, 174], [220, 165], [280, 140]]})
        assert done["kind"] == "valley"
        # 3. a flight of two keys placed on the map (no altitude: above the ground there)
        m = done["map"]
        keys = [{"frame": 0, "position": [m["x0"] + 300, m["y0"] + 300, None], "heading": 30},
                {"frame": 3, "position": [m["x0"] + 1500, m["y0"] + 1400, None], "heading": 45, "pitch": -15}]
        _call(base, token, "/api/keys", {"keys": keys})
        # 4. export the spec (and the strokes with it) and the terrain the page shows
        saved = _call(base, token, "/api/save", {"what": "spec", "name": "valley",
                                                 "view": {"rig": "mono", "width": 64, "height": 36}})
        names = {Path(p).name for p in saved["written"]}
        assert names == {"valley.yaml", "valley-strokes.yaml", "valley-strokes.svg", "valley-cam.yaml",
                         "valley-base.exr"}  # the doc's table
        _call(base, token, "/api/save", {"what": "terrain", "name": "valley", "format": ".exr"})
        _call(base, token, "/api/save", {"what": "tgs", "name": "valley"})
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 0
    # 5. the doc's replay line, its optional --base given (an fBm base), no noise: the page's own but for OUT
    replay = _shown("farm terrain sketch NAME")
    replay = re.sub(r"\[--noise[^\]]*\]", "", replay).replace("[", "").replace("]", "")
    replay = " ".join(replay.replace("NAME", "valley").split())
    assert replay.replace("OUT", "valley") in saved["commands"]
    replay = replay.replace("OUT", "valley-replayed")
    out = subprocess.run(replay, shell=True, cwd=folder, capture_output=True, text=True, env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr
    np.testing.assert_array_equal(read_heightfield(str(folder / "valley-replayed.exr")).heights,
                                  read_heightfield(str(folder / "valley.exr")).heights)
    # 6. farm run the exported spec
    run = _inline("farm run NAME").replace("NAME", "valley")
    out = subprocess.run(run, shell=True, cwd=folder, capture_output=True, text=True, env=_env(), timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    frames = sorted(p.name for p in (folder / "renders" / "valley").glob("*.png"))
    assert frames == [f"valley.{f:04d}.png" for f in range(4)], frames
    assert (folder / "valley.tgs").read_bytes().count(b"FRend") == 2
