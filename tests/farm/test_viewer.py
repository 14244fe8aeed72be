"""The report's viewer in headless Chromium (Playwright, the system chromium): it loads from file:// with no
network, plays, and a screenshot at a known view direction shows the colour that docs/conventions.md's
fisheye (or equirect) layout puts there, computed here by brute force from the forward formulas."""
from __future__ import annotations

import math
import os
import shutil
import time

import numpy as np
import pytest

from farm.events import Done, RunEnded, RunStarted
from farm.journal import Journal
from farm.layout import GRAPH_NAME, state_dir
from farm.report import write_report
from farm.verify import file_record
from jobs.graph import Task, TaskGraph, write_graph
from projections.imageio import read_image, write_frame

pytestmark = pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed")

S = 256
#: linear colours of the dome master's image quadrants (top-left, top-right, bottom-left, bottom-right)
QUADRANTS = {"TL": (1.0, 0.0, 0.0), "TR": (0.0, 1.0, 0.0), "BL": (0.0, 0.0, 1.0), "BR": (1.0, 1.0, 0.0)}
SRGB = {"TL": (255, 0, 0), "TR": (0, 255, 0), "BL": (0, 0, 255), "BR": (255, 255, 0), "out": (24, 24, 24)}


def _quadrant_frame(gain: float = 1.0) -> np.ndarray:
    j, i = np.meshgrid(np.arange(S), np.arange(S))
    x, y = 2 * (j + 0.5) / S - 1, 1 - 2 * (i + 0.5) / S
    img = np.zeros((S, S, 3), np.float32)
    for name, c in QUADRANTS.items():
        sel = ((x < 0) if name[1] == "L" else (x >= 0)) & ((y >= 0) if name[0] == "T" else (y < 0))
        img[sel] = np.array(c, np.float32) * gain
    img[x * x + y * y > 1] = 0.0
    return img


def _fisheye_dirs(tilt: float, aperture: float = 180.0) -> np.ndarray:
    """docs/conventions.md: θ = r·aperture/2, φ = atan2(y, x), (sinθ cosφ, cosθ, −sinθ sinφ), tilted toward the front."""
    j, i = np.meshgrid(np.arange(S), np.arange(S))
    x, y = 2 * (j + 0.5) / S - 1, 1 - 2 * (i + 0.5) / S
    r = np.sqrt(x * x + y * y)
    th, ph = r * math.radians(aperture) / 2, np.arctan2(y, x)
    d = np.stack([np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)], -1)
    t = math.radians(tilt)
    rot = np.stack([d[..., 0], d[..., 1] * math.cos(t) - d[..., 2] * math.sin(t),
                    d[..., 1] * math.sin(t) + d[..., 2] * math.cos(t)], -1)
    rot[r > 1] = 0.0
    return rot


def _looking(yaw: float, pitch: float) -> np.ndarray:
    y, p = math.radians(yaw), math.radians(pitch)
    return np.array([math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p)])


def _expected_quadrant(yaw: float, pitch: float, tilt: float) -> str:
    """The quadrant of the dome-master pixel that sees (yaw, pitch); "out" when none is within 2 degrees."""
    dots = _fisheye_dirs(tilt) @ _looking(yaw, pitch)
    i, j = np.unravel_index(np.argmax(dots), dots.shape)
    if dots[i, j] < math.cos(math.radians(2)):
        return "out"
    return ("T" if i < S / 2 else "B") + ("L" if j < S / 2 else "R")


def _job(root: str, frames: dict[str, np.ndarray], meta: dict, name: str = "view") -> None:
    """A finished job of the given final frames: its graph and a journal of their completions."""
    sd = state_dir(root, name)
    os.makedirs(sd, exist_ok=True)
    tasks, t0 = [], time.time() - 10
    for k, (rel, img) in enumerate(frames.items()):
        write_frame(os.path.join(root, rel), {"rgb": img}, ("rgb",), meta)
        tasks.append(Task(f"assemble.{k:04d}", "assemble", k, {}, outputs=(rel,)))
    write_graph(TaskGraph(tuple(tasks), name=name), os.path.join(sd, GRAPH_NAME))
    j = Journal(sd)
    j.append(RunStarted(t0, name, name, len(tasks), len(tasks), None, None))
    for k, t in enumerate(tasks):
        j.append(Done(t0 + k + 1, t.id, 1, "tcp://w:1", t0 + k, t0 + k + 1, (file_record(root, t.outputs[0]),)))
    j.append(RunEnded(t0 + 9, False, len(tasks), 0))
    j.close()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, path):
    page = browser.new_page(viewport={"width": 1100, "height": 1400})
    errors, requests = [], []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto("file://" + path)
    page.wait_for_function("document.getElementById('tgs-viewer') && "
                           "Number(document.getElementById('tgs-viewer').dataset.drawn) > 0", timeout=30000)
    return page, errors, requests


def _centre(page, tmp_path, name="shot.png") -> np.ndarray:
    png = tmp_path / name
    png.write_bytes(page.locator("#tgs-viewer canvas.view").screenshot())
    px = read_image(str(png)).pixels[..., :3]
    h, w = px.shape[:2]
    block = px[h // 2 - 2:h // 2 + 3, w // 2 - 2:w // 2 + 3]
    return np.round(block.reshape(-1, 3) * 255)


@pytest.mark.parametrize("tilt", [0.0, 60.0])
def test_dome_viewer_loads_plays_and_looks_where_it_is_told(browser, tmp_path, tilt):
    root = str(tmp_path / "out")
    frames = {f"dome.{k:04d}.exr": _quadrant_frame(0.6 + 0.08 * k) for k in range(5)}
    frames["dome.0000.exr"] = _quadrant_frame(1.0)
    _job(root, frames, {"tgs:assembly": "fisheye", "tgs:tilt": tilt, "tgs:aperture": 180.0})
    info = write_report(root)
    page, errors, requests = _open(browser, info.path)
    assert errors == [] and all(u.startswith(("file://", "data:")) for u in requests)  # nothing from a network
    assert page.evaluate("window.tgsViewer.state.tilt") == tilt  # from the frames' metadata
    views = [(45, 30), (-45, 30), (135, 30), (-135, 30), (10, 70), (170, 5), (-80, 15), (30, 10), (-30, 10)]
    seen = set()
    for yaw, pitch in views:
        want = _expected_quadrant(yaw, pitch, tilt)
        seen.add(want)
        page.evaluate("v => window.tgsViewer.set(v)", {"yaw": yaw, "pitch": pitch, "fov": 60, "frame": 0, "seat": 0})
        got = _centre(page, tmp_path)
        assert np.abs(got - np.array(SRGB[want])).max() <= 30, (yaw, pitch, want, got[0])
    assert len(seen - {"out"}) >= 3  # the views cover the quadrants: the test can tell them apart
    # play: the frame index advances, and keeps going
    page.evaluate("window.tgsViewer.play()")
    page.wait_for_function("document.getElementById('tgs-viewer').dataset.frame !== '0'", timeout=15000)
    first = page.evaluate("document.getElementById('tgs-viewer').dataset.frame")
    page.wait_for_function(f"document.getElementById('tgs-viewer').dataset.frame !== '{first}'", timeout=15000)
    page.evaluate("window.tgsViewer.pause()")
    # scrub: the slider picks a frame
    page.locator("#tgs-viewer input.scrub").fill("3")
    page.wait_for_function("document.getElementById('tgs-viewer').dataset.frame === '3'", timeout=15000)
    assert errors == []
    page.close()


def test_panorama_and_stereo_viewers(browser, tmp_path):
    # an equirect whose left half is red and right half blue: looking right (yaw 90) is the right half
    h, w = 128, 256
    pano = np.zeros((h, w, 3), np.float32)
    pano[:, : w // 2] = (1, 0, 0)
    pano[:, w // 2:] = (0, 0, 1)
    root = str(tmp_path / "pano")
    _job(root, {f"pano.{k:04d}.exr": pano for k in range(3)}, {"tgs:assembly": "equirect"})
    page, errors, _ = _open(browser, write_report(root).path)
    for yaw, want in ((90, (0, 0, 255)), (-90, (255, 0, 0))):
        page.evaluate("v => window.tgsViewer.set(v)", {"yaw": yaw, "pitch": 0, "fov": 60})
        assert np.abs(_centre(page, tmp_path) - np.array(want)).max() <= 30
    assert errors == []
    page.close()
    # a stereo pair: the anaglyph takes red from the left eye, green and blue from the right
    root = str(tmp_path / "stereo")
    left = np.full((60, 80, 3), (1.0, 0.0, 0.0), np.float32)
    right = np.full((60, 80, 3), (0.0, 1.0, 1.0), np.float32)
    sd = state_dir(root, "pair")
    os.makedirs(sd, exist_ok=True)
    outs = ("pair.L.0000.png", "pair.R.0000.png")
    for rel, img in zip(outs, (left, right)):
        write_frame(os.path.join(root, rel), {"rgb": img}, ("rgb",), {})
    write_graph(TaskGraph((Task("assemble.0000", "assemble", 0, {}, outputs=outs),), name="pair"),
                os.path.join(sd, GRAPH_NAME))
    j = Journal(sd)
    t0 = time.time() - 5
    j.append(RunStarted(t0, "pair", "pair", 1, 1, None, None))
    j.append(Done(t0 + 1, "assemble.0000", 1, "tcp://w:1", t0, t0 + 1, tuple(file_record(root, o) for o in outs)))
    j.close()
    page, errors, _ = _open(browser, write_report(root).path)
    assert np.abs(_centre(page, tmp_path) - np.array((255, 255, 255))).max() <= 30  # red + cyan
    page.locator("#tgs-viewer select.stereo").select_option("side_by_side")
    page.wait_for_function("Number(document.getElementById('tgs-viewer').dataset.drawn) > 1")
    png = tmp_path / "sbs.png"
    png.write_bytes(page.locator("#tgs-viewer canvas.view").screenshot())
    px = np.round(read_image(str(png)).pixels[..., :3] * 255)
    hh, ww = px.shape[:2]
    assert np.abs(px[hh // 2, ww // 4] - (255, 0, 0)).max() <= 30 and np.abs(px[hh // 2, 3 * ww // 4] - (0, 255, 255)).max() <= 30
    assert errors == []
    page.close()
