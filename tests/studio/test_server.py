"""The studio's server over real HTTP: the token, its own files only, save names, body limits; `farm studio`."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from studio.server import Server
from studio.session import Session

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("studio")
    srv = Server(Session.flat(size=65, cell=20.0, view=(160, 90)), str(folder), max_body=64 << 10).start_in_thread()
    yield srv
    srv.stop()


def call(srv, path: str, body=None, token: str | None = "auto", raw: bytes | None = None, headers=None):
    """(status, body bytes) of one request; ``token`` "auto" sends the server's in the header."""
    headers = dict(headers or {})
    if token == "auto":
        headers["X-Studio-Token"] = srv.token
    elif token is not None:
        headers["X-Studio-Token"] = token
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    if data is not None:
        headers["Content-Type"] = "application/json"
    req = urllib.request.Request(srv.base + path, data=data, headers=headers, method="POST" if data else "GET")
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


@pytest.mark.parametrize("path", ["/", "/api/state", "/api/view.png", "/static/studio.js", "/api/nothing"])
def test_requests_without_the_token_get_403(server, path):
    assert call(server, path, token=None)[0] == 403
    assert call(server, path, token="wrong" + server.token)[0] == 403
    assert call(server, f"{path}?token=", token=None)[0] == 403


def test_posts_without_the_token_change_nothing(server):
    before = json.loads(call(server, "/api/state")[1])["revision"]
    status, _ = call(server, "/api/stroke", {"mode": "mountain", "points": [[10, 60], [80, 20], [150, 60]]},
                     token=None)
    assert status == 403
    assert json.loads(call(server, "/api/state")[1])["revision"] == before


def test_the_token_in_the_url_opens_the_page_and_its_files(server):
    status, page = call(server, f"/?token={server.token}", token=None)
    assert status == 200 and b"farm studio" in page and server.token.encode() in page  # its own files' URLs
    for name in ("studio.js", "studio.css"):
        assert call(server, f"/static/{name}?token={server.token}", token=None)[0] == 200
    png = call(server, "/api/view.png")[1]
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/%2e%2e%2fserver.py", "/static/__init__.py",
                                  "/static/..%2F..%2Fpyproject.toml", "/../pyproject.toml", "/static/"])
def test_only_the_pages_own_files_are_served(server, path):
    status, body = call(server, path)
    assert status == 404 and b"import" not in body


@pytest.mark.parametrize("name", ["../escape", "..", "sub/x", "/tmp/x", "x.yaml", ".x", "x\n"])
def test_a_save_name_that_could_leave_the_folder_is_refused(server, name):
    before = set(os.listdir(os.path.dirname(server.folder)))
    status, body = call(server, "/api/save", {"what": "strokes", "name": name})
    assert status == 400 and json.loads(body)["error"].startswith("name: ")
    assert os.listdir(server.folder) == []
    assert set(os.listdir(os.path.dirname(server.folder))) == before  # nothing written beside the folder


def test_a_body_over_the_limit_is_refused(server):
    status, _ = call(server, "/api/import", raw=b'{"kind": "tgs", "text": "' + b"x" * (70 << 10) + b'"}')
    assert status == 413


@pytest.mark.parametrize("body, field", [
    (b"not json", "body"), (b"[1, 2]", "body"),
    (json.dumps({"mode": "mountain", "points": [[1, 2]]}).encode(), "stroke.points"),
    (json.dumps({"mode": "mountain", "points": [[1, 2], [3, None]]}).encode(), "stroke.points[1]"),
])
def test_a_bad_stroke_is_a_400_naming_the_field(server, body, field):
    status, answer = call(server, "/api/stroke", raw=body)
    assert status == 400 and json.loads(answer)["error"].startswith(field)


def test_a_stroke_off_the_terrain_is_a_400_and_changes_nothing(server):
    before = json.loads(call(server, "/api/state")[1])
    status, answer = call(server, "/api/stroke", {"mode": "mountain", "points": [[10, 2], [80, 1], [150, 2]]})
    assert status == 400 and "does not lie on the terrain" in json.loads(answer)["error"]
    assert json.loads(call(server, "/api/state")[1])["strokes"] == before["strokes"]


def test_keys_placed_without_an_altitude_fly_above_the_ground(server):
    status, answer = call(server, "/api/keys", {"keys": [{"frame": 0, "position": [300.0, 400.0, None]}],
                                               "agl": 120})
    assert status == 200
    assert json.loads(answer)["keys"][0]["position"] == [300.0, 400.0, 120.0]  # a flat terrain at 0 m
    status, answer = call(server, "/api/keys", {"keys": [{"frame": 0, "position": [0, 0, 0], "fov": 0}]})
    assert status == 400 and json.loads(answer)["error"].startswith("keys[0].fov")


def test_farm_studio_prints_a_tokened_url_serves_it_and_stops_on_ctrl_c(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "farm.cli", "studio", "--no-browser", "--size", "33",
                             "--folder", str(tmp_path / "out"), "--view", "64x36"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = proc.stdout.readline()
        url = proc.stdout.readline().strip()
        assert "flat at 0 m" in first and url.startswith("http://127.0.0.1:") and "/?token=" in url
        base, token = url.split("/?token=")
        assert len(token) >= 32
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + "/api/state", timeout=30)
        assert e.value.code == 403
        assert (tmp_path / "out").is_dir()
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "Traceback" not in err


def test_farm_studio_refuses_bad_input_without_a_traceback(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from farm.cli import cli

    monkeypatch.chdir(tmp_path)
    for args, expected in ((["missing.ter"], "no such file"), (["--view", "10x"], "WIDTHxHEIGHT"),
                           (["--fbm", "1", "--size", "1"], "size"), (["--fbm", "1", "x.ter"], "not both")):
        (tmp_path / "x.ter").write_bytes(b"")
        out = CliRunner().invoke(cli, ["studio", "--no-browser", *args])
        assert out.exit_code == 2 and expected in out.output, (args, out.output)
        assert out.exception is None or isinstance(out.exception, SystemExit), out.exception


def test_saves_write_what_they_say(server):
    from projections.imageio import read_image
    from terrain.formats import read_heightfield

    status, answer = call(server, "/api/save", {"what": "image", "name": "view"})
    assert status == 200
    img = read_image(json.loads(answer)["written"][0])
    assert img.pixels.shape[:2] == (90, 160)
    for fmt in (".ter", ".asc"):
        status, answer = call(server, "/api/save", {"what": "terrain", "name": "t", "format": fmt})
        assert status == 200
        assert read_heightfield(json.loads(answer)["written"][0]).shape == (65, 65)
    status, answer = call(server, "/api/save", {"what": "terrain", "name": "t", "format": ".bmp"})
    assert status == 400 and json.loads(answer)["error"].startswith("format: expected one of .ter")
    status, answer = call(server, "/api/save", {"what": "terrain", "name": "t", "format": ".hgt"})
    assert status == 400 and ".hgt" not in json.loads(answer)["error"].split("got")[0]  # read-only: not offered
    status, answer = call(server, "/api/save", {"what": "everything", "name": "t"})
    assert status == 400 and json.loads(answer)["error"].startswith("what: ")
    for name in os.listdir(server.folder):
        os.remove(os.path.join(server.folder, name))  # the name tests expect an empty folder
