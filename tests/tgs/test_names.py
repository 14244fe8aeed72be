"""tgs_interp keeps each script's InitAnim: its directory and base name, with only the view added, and its
start frame (tested on the real sample scripts)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from tgs import InterpOptions, TgsError, parse_script, plan_interp, read_script
from tgs.cli import main

SAMPLES = Path(__file__).resolve().parent / "data"  # copies of shared/samples/tgs
QUADROPOLIS = SAMPLES / "quadropolis_2339_skybox_render.tgs"
CASTLE = SAMPLES / "castle-game_sunset_background_render_script.tgs"


def run(args, capsys):
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def init_lines(path: Path) -> list[str]:
    return [ln for ln in path.read_text().splitlines() if ln.startswith("InitAnim")]


def test_quadropolis_keeps_its_windows_directory(tmp_path, capsys):
    code, se = run([QUADROPOLIS, "-n", 0, "-o", tmp_path], capsys)
    assert code == 0, se
    out = tmp_path / "quadropolis_2339_skybox_render.interp.tgs"
    assert init_lines(out) == ['InitAnim "C:\\myskybox", 1']  # as the user wrote it (the sample has a comma too)
    side = json.loads((tmp_path / "quadropolis_2339_skybox_render.views.json").read_text())
    assert [im["image_path"] for im in side["images"]] == [f"C:\\myskybox{i:04d}" for i in range(1, 7)]
    assert [im["image"] for im in side["images"]] == [f"myskybox{i:04d}" for i in range(1, 7)]


def test_views_add_only_the_view_to_the_users_base(tmp_path, capsys):
    code, se = run([CASTLE, "-n", 0, "-s", 0.1, "-f", 2, "-o", tmp_path], capsys)
    assert code == 0, se
    stem = "castle-game_sunset_background_render_script"
    assert init_lines(tmp_path / f"{stem}.L.tgs") == ['InitAnim "rendered_background.L.", 1']
    assert init_lines(tmp_path / f"{stem}.R.tgs") == ['InitAnim "rendered_background.R.", 1']
    code, se = run([QUADROPOLIS, "-n", 0, "-c", 6, "-f", 1, "-o", tmp_path / "c"], capsys)
    assert code == 0, se
    st = read_script(tmp_path / "c" / "quadropolis_2339_skybox_render.0003.t.tgs").states()
    assert [(s.base, s.frame) for s in st] == [("C:\\myskybox.t.", 3)]


def test_the_start_frame_is_kept_and_tweens_follow_it(capsys, tmp_path):
    p = tmp_path / "late.tgs"
    p.write_text('InitAnim "D:\\shots\\late_", 120\nCamPos 0 0 5\nFRend\nCamPos 8 0 5\nFRend\n')
    code, se = run([p, "-n", 3, "-o", tmp_path / "o"], capsys)
    assert code == 0, se
    st = read_script(tmp_path / "o" / "late.interp.tgs").states()
    assert [s.frame for s in st] == [120, 121, 122, 123, 124]
    assert {s.base for s in st} == {"D:\\shots\\late_"}
    code, se = run([p, "-n", 1, "-c", 5, "-f", 6, "-o", tmp_path / "f"], capsys)
    assert code == 0, se
    assert init_lines(tmp_path / "f" / "late.b.tgs") == ['InitAnim "D:\\shots\\late_b.", 120']


def test_each_frame_keeps_the_base_of_the_keyframe_before_it():
    s = parse_script('InitAnim "a/", 1\nCamPos 0 0 0\nFRend\nCamPos 3 0 0\nFRend\n'
                     'InitAnim "b/", 50\nCamPos 6 0 0\nFRend\n', "two.tgs")
    r = plan_interp(s, InterpOptions(tweens=2, interp="linear"))
    # frames are renumbered from the first start frame; the second InitAnim's base applies from its keyframe on
    assert [(im.state.base, im.state.frame) for im in r.images] == [
        ("a/", 1), ("a/", 2), ("a/", 3), ("a/", 4), ("a/", 5), ("a/", 6), ("b/", 7)]
    assert [c.args for c in r.scripts["two.interp.tgs"].commands if c.name == "InitAnim"] == [("a/", 1), ("b/", 7)]


def test_without_initanim_the_stem_names_the_images_and_prefixes_go_first(tmp_path, capsys):
    p = tmp_path / "fly.tgs"
    p.write_text("CamPos 0 0 5\nFRend\nCamPos 4 0 5\nFRend\n")
    code, se = run([p, "-n", 0, "-s", 1, "-f", 2, "--image-prefix", "renders\\", "-o", tmp_path / "o"], capsys)
    assert code == 0, se
    assert init_lines(tmp_path / "o" / "fly.L.tgs") == ['InitAnim "renders\\fly.L.", 1']
    code, se = run([CASTLE, "-n", 0, "--image-prefix", "X:/", "-o", tmp_path / "p"], capsys)
    assert code == 0, se
    assert init_lines(tmp_path / "p" / f"{CASTLE.stem}.interp.tgs") == ['InitAnim "X:/rendered_background", 1']


@pytest.mark.parametrize("base, view, expected", [
    ("C:\\myskybox", "f", "C:\\myskybox.f."), ("shots/", "L", "shots/L."), ("a_", "t", "a_t."),
    ("a.", "R", "a.R."), ("", "d", "d."), ("x-", "b", "x-b."),
])
def test_image_base_adds_a_separator_only_where_needed(base, view, expected):
    from tgs.interp import image_base

    assert image_base(base, "stem", view) == expected and image_base(base, "stem") == base


def test_image_names_that_collide_are_refused():
    # frame 0 of base "a1" and frame 10000 of base "a" are both a10000
    s = parse_script('InitAnim "a1", 0\nCamPos 0 0 0\nFRend\nInitAnim "a", 5\nCamPos 1 0 0\nFRend\n', "c.tgs")
    with pytest.raises(TgsError, match="two images would both be written as 'a10000' .frames 0 and 10000."):
        plan_interp(s, InterpOptions(tweens=9999, interp="linear"))
