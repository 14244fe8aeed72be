"""The studio in a real browser (headless system Chromium through Playwright): strokes drawn with the mouse,
undo, the picture after a stroke, keyframes placed by clicks on the map, exports and imports.

One server and one browser for the module; each test starts from a cleared sketch and an empty flight.
"""
from __future__ import annotations

import importlib.util
import io
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("playwright.sync_api")
pytestmark = pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed")

from studio.server import Server  # noqa: E402
from studio.session import BaseTerrain, Session  # noqa: E402
from terrain.morph_sources import SketchCamera  # noqa: E402
from terrain.sketch import silhouette  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _library_tests():
    """tests/terrain/test_sketch.py: its base terrain, camera, strokes and silhouette measure."""
    spec = importlib.util.spec_from_file_location("_studio_sketch_tests", ROOT / "tests" / "terrain" / "test_sketch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LIB = _library_tests()
CAM = LIB.CAM
SKETCH_CAMERA = SketchCamera(position=CAM.position, heading=CAM.heading, pitch=CAM.pitch, bank=CAM.bank,
                             fov=CAM.fov, width=CAM.width, height=CAM.height)


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    folder = tmp_path_factory.mktemp("studio-browser")
    base = LIB.gentle_base()
    session = Session(base, BaseTerrain("built"), SKETCH_CAMERA)
    srv = Server(session, str(folder)).start_in_thread()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture
def page(studio, browser):
    studio.session.set_camera(SKETCH_CAMERA)  # every test draws through the library tests' camera
    studio.session.clear()
    studio.session.set_plan([])
    pg = browser.new_page(viewport={"width": 1400, "height": 900})
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(studio.url)
    pg.wait_for_selector('body[data-updates="1"]', timeout=60_000)
    yield pg
    pg.close()
    assert not errors, errors


def _updates(pg) -> int:
    return int(pg.evaluate("document.body.dataset.updates"))


def _wait_update(pg, before: int) -> None:
    pg.wait_for_function(f"Number(document.body.dataset.updates) > {before}", timeout=60_000)


def draw(pg, points, steps: int = 20) -> None:
    """A stroke with the mouse over the view: press, move along the polyline, release; wait for the picture."""
    box = pg.locator("#ink").bounding_box()
    before = _updates(pg)
    pg.mouse.move(box["x"] + points[0][0], box["y"] + points[0][1])
    pg.mouse.down()
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        for t in range(1, steps + 1):
            pg.mouse.move(box["x"] + x0 + (x1 - x0) * t / steps, box["y"] + y0 + (y1 - y0) * t / steps)
    pg.mouse.up()
    _wait_update(pg, before)


def click(pg, selector: str) -> None:
    before = _updates(pg)
    pg.click(selector)
    _wait_update(pg, before)


def view_pixels(pg) -> np.ndarray:
    """The view as the page shows it (a screenshot of the element), as an (H, W, 3) array."""
    from PIL import Image

    box = pg.locator("#view").bounding_box()  # at a fractional offset: clip whole page pixels
    clip = {"x": round(box["x"]), "y": round(box["y"]), "width": CAM.width, "height": CAM.height}
    return np.asarray(Image.open(io.BytesIO(pg.screenshot(clip=clip))).convert("RGB"), np.float64)


def test_a_mouse_stroke_raises_the_terrain_and_its_silhouette_follows_the_stroke(page, studio):
    session = studio.session
    base = session.heightfield().heights.copy()
    base_sil = silhouette(session.heightfield(), CAM)
    stroke = LIB.STROKES["mountain"]
    draw(page, stroke.points)
    [(step, drawn)] = session.strokes()
    assert drawn.mode == "mountain" and len(drawn.points) > 50  # the page sent the mouse's path
    hf = session.heightfield()
    edit = session.steps[-1].sketch.edits[-1]
    fp = edit.footprint(hf.shape)
    assert fp.any() and (hf.heights[fp] >= base[fp]).all() and (hf.heights - base).max() > 30.0
    np.testing.assert_array_equal(hf.heights[~fp], base[~fp])
    # the library tests' measure: where the stroke rises clear of the old skyline, the new skyline is the stroke
    sil = silhouette(hf, CAM)
    cols = np.arange(CAM.width) + 0.5
    xy = stroke.xy
    order = np.argsort(xy[:, 0])
    stroke_y = np.interp(cols, xy[order, 0], xy[order, 1])
    drawn_cols = (cols > xy[:, 0].min() + 2) & (cols < xy[:, 0].max() - 2) & (stroke_y < base_sil - 3)
    assert drawn_cols.sum() > 60
    err = LIB.distance_to_polyline(np.c_[cols, sil][drawn_cols], xy)
    assert err.max() < 2.5, f"silhouette strays {err.max():.2f} px from the stroke"
    assert err.mean() < 0.5


def test_undo_restores_the_heights_bit_for_bit_and_redo_the_stroke(page, studio):
    session = studio.session
    before = session.heightfield().heights.copy()
    draw(page, LIB.STROKES["range"].points)
    after = session.heightfield().heights.copy()
    assert not np.array_equal(after, before)
    assert not page.locator("#undo").is_disabled()
    click(page, "#undo")
    np.testing.assert_array_equal(session.heightfield().heights, before)
    click(page, "#redo")
    np.testing.assert_array_equal(session.heightfield().heights, after)
    click(page, '#strokes button[data-stroke="0"]')  # the stroke list's ×: that stroke out
    assert session.strokes() == []
    np.testing.assert_array_equal(session.heightfield().heights, before)
    click(page, "#undo")
    np.testing.assert_array_equal(session.heightfield().heights, after)
    click(page, "#clear")
    np.testing.assert_array_equal(session.heightfield().heights, before)


def test_a_screenshot_after_a_stroke_is_not_blank_and_shows_the_new_ridge(page, studio):
    old = view_pixels(page)
    base_sil = silhouette(studio.session.heightfield(), CAM)
    stroke = LIB.STROKES["mountain"]
    draw(page, stroke.points)
    new = view_pixels(page)
    assert new.shape[:2] == (CAM.height, CAM.width)
    assert new.std() > 10 and len(np.unique(new.reshape(-1, 3), axis=0)) > 200  # a picture, not a blank
    # between the stroke and the old skyline the page showed sky; now it shows the mountain
    rows = np.arange(CAM.height)[:, None] + 0.5
    cols = np.arange(CAM.width) + 0.5
    xy = stroke.xy
    order = np.argsort(xy[:, 0])
    stroke_y = np.interp(cols, xy[order, 0], xy[order, 1])
    inside = (cols > xy[:, 0].min() + 3) & (cols < xy[:, 0].max() - 3)
    ridge = inside & (rows > stroke_y + 2) & (rows < base_sil - 2)
    sky = np.broadcast_to(rows < stroke_y.min() - 8, ridge.shape)  # above the peak: sky before and after
    assert ridge.sum() > 500
    change = np.abs(new - old).sum(axis=-1)
    assert change[ridge].mean() > 40 and change[sky].mean() < 3
    sky_colour = old[sky].mean(axis=0)
    assert np.abs(new[ridge] - sky_colour).sum(axis=-1).mean() > 40  # the ridge is not the sky's colour


def test_keyframes_clicked_on_the_map_are_exported_where_they_were_clicked(page, studio, tmp_path):
    import tgs
    import yaml

    from studio.exports import import_tgs
    from studio.views import MapFrame

    frame = MapFrame(**{k: v for k, v in studio.session.state()["map"].items()})
    box = page.locator("#map").bounding_box()
    assert (round(box["width"]), round(box["height"])) == (frame.width, frame.height)  # a map pixel is a page pixel
    clicks = [(40.3, 300.6), (150.0, 180.2), (290.7, 60.5), (380.1, 140.9)]
    for u, v in clicks:
        before = _updates(page)
        page.mouse.click(box["x"] + u, box["y"] + v)
        _wait_update(page, before)
    keys = studio.session.plan.keys
    assert [k.frame for k in keys] == [0, 24, 48, 72]
    page.fill("#save-name", "flight")
    page.click("#save-spec")
    page.wait_for_function("(document.body.dataset.saved || '').includes('flight.yaml')", timeout=60_000)
    spec = yaml.safe_load((Path(studio.folder) / "flight.yaml").read_text())
    exported = spec["camera"]["keyframes"]
    assert [k["frame"] for k in exported] == [0, 24, 48, 72]
    for (u, v), k in zip(clicks, exported):
        mu, mv = frame.to_map(k["position"][0], k["position"][1])
        assert abs(mu - u) <= 1.0 and abs(mv - v) <= 1.0, ((u, v), (float(mu), float(mv)))
        # placed 150 m above the ground there
        assert k["position"][2] == pytest.approx(studio.session.ground(*k["position"][:2]) + 150.0, abs=0.01)
    # the path is drawn from the farm's interpolation; the exported spec loads as a job
    import farm

    job = farm.load_spec(Path(studio.folder) / "flight.yaml")
    assert job.frames == tuple(range(73)) and job.terrain.kind == "sketch"
    # the .tgs export reads back with the same keys
    page.click("#save-tgs")
    page.wait_for_function("(document.body.dataset.saved || '').includes('flight.tgs')", timeout=60_000)
    path = Path(studio.folder) / "flight.tgs"
    spacing = float(studio.session.base_hf.spacing)
    read = tgs.load_camera_path(str(path), spacing=spacing)
    assert len(read) == 4
    for a, b in zip(read, keys):
        np.testing.assert_allclose(a.position, b.position, atol=1e-6)
        assert (a.heading, a.pitch, a.bank, a.fov) == pytest.approx((b.heading, b.pitch, b.bank, b.fov), abs=1e-6)
    assert [k.frame for k in import_tgs(path.read_bytes().decode(), "flight.tgs", spacing)] == [0, 24, 48, 72]


@pytest.mark.slow  # the page's further interactions; the browser checks stay in the default suite
def test_a_keyframe_drags_its_fields_edit_and_an_imported_tgs_replaces_the_flight(page, studio, tmp_path):
    box = page.locator("#map").bounding_box()
    for u, v in ((60.0, 300.0), (300.0, 100.0)):
        before = _updates(page)
        page.mouse.click(box["x"] + u, box["y"] + v)
        _wait_update(page, before)
    before = _updates(page)
    page.mouse.move(box["x"] + 300.0, box["y"] + 100.0)
    page.mouse.down()
    page.mouse.move(box["x"] + 250.0, box["y"] + 200.0, steps=8)
    page.mouse.up()
    _wait_update(page, before)
    from studio.views import MapFrame

    frame = MapFrame(**studio.session.state()["map"])
    moved = studio.session.plan.keys[1]
    assert np.allclose(frame.to_map(*moved.position[:2]), (250.0, 200.0), atol=1.0)
    # the heading handle: the end of a key's line turns it to face the pointer (east of it: heading 90)
    k0 = studio.session.plan.keys[0]
    u0, v0 = frame.to_map(*k0.position[:2])
    a = np.radians(k0.heading)
    before = _updates(page)
    page.mouse.move(box["x"] + u0 + 14 * np.sin(a), box["y"] + v0 - 14 * np.cos(a))
    page.mouse.down()
    page.mouse.move(box["x"] + u0 + 30, box["y"] + v0, steps=6)
    page.mouse.up()
    _wait_update(page, before)
    assert studio.session.plan.keys[0].heading == pytest.approx(90.0, abs=2.0)
    assert studio.session.plan.keys[0].position == k0.position
    # the heading field of the second key
    before = _updates(page)
    page.fill('#keys input[data-key="1"][data-field="heading"]', "123.5")
    page.dispatch_event('#keys input[data-key="1"][data-field="heading"]', "change")
    _wait_update(page, before)
    assert studio.session.plan.keys[1].heading == 123.5
    # scrub to a frame between the keys: a preview from the camera there, in a dome
    page.select_option("#rig", "fisheye")
    page.fill("#scrub", "12")
    page.dispatch_event("#scrub", "input")
    page.wait_for_function("document.getElementById('preview').src.includes('rig=fisheye') && "
                           "document.getElementById('preview').complete && "
                           "document.getElementById('preview').naturalWidth > 0", timeout=60_000)
    assert page.evaluate("document.getElementById('preview').naturalWidth") == 256
    # import a script: its keys replace the flight
    script = tmp_path / "other.tgs"
    script.write_bytes(b'InitAnim "o.", 5\r\nCamPos 10, 20, 5\r\nFRend\r\nInitAnim "o.", 40\r\nCamPos 30, 20, 6\r\n'
                       b'CamH 90\r\nFRend\r\n')
    before = _updates(page)
    page.set_input_files("#import", str(script))
    _wait_update(page, before)
    keys = studio.session.plan.keys
    spacing = studio.session.base_hf.spacing
    assert [k.frame for k in keys] == [5, 40] and keys[1].position == (30 * spacing, 20 * spacing, 6 * spacing)
    assert keys[1].heading == 90.0


@pytest.mark.slow  # the page's further interactions; the browser checks stay in the default suite
def test_shift_drag_orbits_the_wheel_dollies_and_the_next_stroke_starts_a_view(page, studio):
    session = studio.session
    start = session.camera
    box = page.locator("#ink").bounding_box()
    before = _updates(page)
    page.keyboard.down("Shift")
    page.mouse.move(box["x"] + 100, box["y"] + 100)
    page.mouse.down()
    page.mouse.move(box["x"] + 140, box["y"] + 100, steps=5)
    page.mouse.up()
    page.keyboard.up("Shift")
    _wait_update(page, before)
    assert session.camera.heading == pytest.approx((start.heading + 10.0) % 360, abs=0.01)  # 40 px × 0.25°
    before = _updates(page)
    page.mouse.move(box["x"] + 160, box["y"] + 90)
    page.mouse.wheel(0, -100)  # toward the scene
    _wait_update(page, before)
    moved = session.camera
    assert moved.heading == session.camera.heading and moved.position != start.position
    draw(page, LIB.STROKES["bump"].points)
    assert [i for i, _ in session.strokes()] == [0] and session.steps[0].camera == moved


@pytest.mark.slow  # the page's further interactions; the browser checks stay in the default suite
def test_the_previews_handles_aim_the_keyframe_at_the_scrubbed_frame(page, studio):
    """Drag up: pitch up a quarter degree a pixel; Shift-drag right: bank; the wheel: the field of view."""
    studio.session.set_plan([{"frame": 0, "position": [300.0, 300.0, 400.0], "heading": 10.0, "pitch": -10.0},
                             {"frame": 24, "position": [900.0, 900.0, 400.0], "heading": 40.0}])
    page.reload()
    page.wait_for_selector('body[data-updates="1"]', timeout=60_000)
    page.wait_for_function("document.getElementById('preview').naturalWidth > 0", timeout=60_000)
    box = page.locator("#preview").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def drag(dx: float, dy: float, shift: bool = False) -> None:
        before = _updates(page)
        if shift:
            page.keyboard.down("Shift")
        page.mouse.move(cx, cy)
        page.mouse.down()
        for i in range(1, 11):
            page.mouse.move(cx + dx * i / 10, cy + dy * i / 10)
        page.mouse.up()
        if shift:
            page.keyboard.up("Shift")
        _wait_update(page, before)

    drag(0, -40)  # 40 px up: 10° more pitch
    first = studio.session.plan.keys[0]
    assert (first.pitch, first.bank, first.fov) == (0.0, 0.0, 60.0)
    drag(24, 0, shift=True)
    assert studio.session.plan.keys[0].bank == 6.0 and studio.session.plan.keys[0].pitch == 0.0
    before = _updates(page)
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -100)  # one notch in: 5° narrower
    _wait_update(page, before)
    assert studio.session.plan.keys[0].fov == 55.0
    assert studio.session.plan.keys[1].pitch == 0.0 and studio.session.plan.keys[1].fov == 60.0  # only the scrubbed key


@pytest.mark.slow  # the page's further interactions; the browser checks stay in the default suite
def test_the_stereo_fields_go_into_the_exported_view(page, studio):
    import yaml

    page.select_option("#rig", "stereo")
    page.fill("#eye-separation", "12.5")
    page.fill("#zero-parallax", "800")
    page.fill("#save-name", "pair")
    page.click("#save-spec")
    page.wait_for_function("(document.body.dataset.saved || '').includes('pair.yaml')", timeout=60_000)
    view = yaml.safe_load((Path(studio.folder) / "pair.yaml").read_text())["view"]
    assert view == {"stereo": {"width": 480, "height": 270, "eye_separation": 12.5, "zero_parallax": 800.0}}
