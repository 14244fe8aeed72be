"""Hostile and broken spec files: each is a problem naming the file and line, found at once, never a traceback."""
import codecs
import time

import pytest

from farm.renderers import RENDERERS
from jobs import SpecValidationError, load_spec, parse_spec
from jobs.errors import FrameCountError, FrameRangeError
from jobs.frames import MAX_FRAMES, parse_frames
from jobs.yamlsource import MAX_ALIAS_VALUES, MAX_DEPTH

from .test_spec import GOOD

# The "billion laughs": 9 levels of 9 aliases expand to 9^9 (387 million) strings.
BOMB = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def load_problems(tmp_path, data: bytes):
    path = tmp_path / "job.yaml"
    path.write_bytes(data)
    with pytest.raises(SpecValidationError) as info:
        load_spec(path, RENDERERS)
    return [str(p) for p in info.value.problems], str(path)


def test_alias_bomb_is_refused_in_milliseconds(tmp_path):
    assert len(BOMB) < 450
    start = time.perf_counter()
    got, f = load_problems(tmp_path, BOMB.encode())
    assert time.perf_counter() - start < 0.5  # was > 120 s at 9 GB
    assert len(got) == 1
    assert got[0].startswith("<spec>: refused: aliases expand this document to ")
    assert f"more than the {MAX_ALIAS_VALUES} that aliases may add" in got[0] and f"({f}:8)" in got[0]


def test_a_few_aliases_are_fine(tmp_path):
    text = GOOD.replace("heading: 45, pitch: -20}", "heading: 45, pitch: &p -20}").replace("pitch: -20}", "pitch: *p}")
    spec = parse_spec(text, str(tmp_path / "job.yaml"), RENDERERS)
    assert spec.camera.keyframes[1].pitch == -20.0


@pytest.mark.parametrize("text,line", [("a: &a [*a]\n", 1), ("x: 1\nb: &b {c: *b}\n", 2)])
def test_recursive_alias(tmp_path, text, line):
    got, f = load_problems(tmp_path, text.encode())
    assert got == [f"<spec>: refused: an alias refers to a list or mapping that contains it (a recursive alias) ({f}:{line})"]


@pytest.mark.parametrize("text", ["x: " + "[" * 5000 + "]" * 5000, "x:\n" + "".join(" " * i + "- \n" for i in range(1, 400)),
                                  "x: " + "{a: " * 3000 + "1" + "}" * 3000])
def test_deep_nesting(tmp_path, text):
    got, f = load_problems(tmp_path, text.encode())
    assert len(got) == 1 and got[0].startswith(f"<spec>: refused: nested deeper than {MAX_DEPTH} levels") and f"({f}:" in got[0]


@pytest.mark.parametrize("bom,name", [(codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"),
                                      (codecs.BOM_UTF32_LE, "UTF-32")])
def test_utf16_and_utf32_files_are_named(tmp_path, bom, name):
    enc = {"UTF-16": "utf-16-le" if bom == codecs.BOM_UTF16_LE else "utf-16-be", "UTF-32": "utf-32-le"}[name]
    got, f = load_problems(tmp_path, bom + GOOD.encode(enc))
    assert got == [f"<spec>: the file is {name} (it starts with a {name} byte-order mark); expected UTF-8: "
                   f"save it as UTF-8 ({f}:1)"]


def test_utf16_without_bom_and_latin1(tmp_path):
    for enc in ("utf-16-le", "utf-16-be"):
        got, f = load_problems(tmp_path, GOOD.encode(enc))
        assert got == [f"<spec>: every other byte is 0: the file looks like UTF-16 (without a byte-order mark); "
                       f"expected UTF-8: save it as UTF-8 ({f}:1)"]
    got, f = load_problems(tmp_path, GOOD.replace("name: demo", "name: caf\u00e9").encode("latin-1"))
    assert got == [f"<spec>: byte 0xe9 at offset 9 is not UTF-8; expected a UTF-8 text file ({f}:1)"]


def test_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "job.yaml"
    path.write_bytes(codecs.BOM_UTF8 + GOOD.encode())
    assert load_spec(path, RENDERERS).name == "demo"


def test_control_character_names_its_line(tmp_path):
    got, f = load_problems(tmp_path, GOOD.replace("format: png", "format: p\x07ng").encode())
    assert got == [f"<spec>: not valid YAML: the character '\\x07' (U+0007) is not allowed in YAML text "
                   f"(special characters are not allowed) ({f}:14)"]


def test_list_and_mapping_keys(tmp_path):
    got, f = load_problems(tmp_path, (GOOD + "? [a, b]\n: 1\n{x: 1}: 2\n").encode())
    assert got == [f"<spec>: a key must be a name, not a list ({f}:15)", f"<spec>: a key must be a name, not a mapping ({f}:17)"]


@pytest.mark.parametrize("key", ["engine", "format"])
def test_a_list_where_a_name_is_expected(tmp_path, key):
    old = {"engine": "engine: builtin", "format": "format: png"}[key]
    got, f = load_problems(tmp_path, GOOD.replace(old, f"{key}: [builtin]").encode())
    assert len(got) == 1 and got[0].startswith(f"render.{key}: expected ") and "got a list" in got[0]


@pytest.mark.parametrize("section", ["terrain:\n  [fbm]", "view: [mono]", "view: 7"])
def test_a_list_where_a_registry_name_is_expected(tmp_path, section):
    head = section.split(":")[0]
    text = GOOD.replace("view:\n  mono: {width: 64, height: 36}", section) if head == "view" else \
        GOOD.replace("terrain:\n  fbm: {seed: 1, size: 65, cell: 30, height: 500}", section)
    got, _ = load_problems(tmp_path, text.encode())
    assert any(g.startswith(f"{head}: expected a mapping with one ") for g in got)


def test_unknown_view_named_as_a_string_lists_the_options(tmp_path):
    got, _ = load_problems(tmp_path, GOOD.replace("mono: {width: 64, height: 36}", "fishey").replace("view:\n  ", "view: ").encode())
    import projections

    assert got[0].startswith(f"view: unknown view 'fishey' (known: {', '.join(projections.RIGS)}); did you mean 'fisheye'?")


@pytest.mark.parametrize("value", ["!!timestamp 2020-13-45", "1" * 5000])
def test_unreadable_scalars(tmp_path, value):
    got, f = load_problems(tmp_path, GOOD.replace("seed: 1,", f"seed: {value},").encode())
    assert len(got) == 1 and "cannot read the value" in got[0] and f"({f}:5)" in got[0]


def test_a_huge_file_is_not_read(tmp_path):
    got, _ = load_problems(tmp_path, GOOD.encode() + b"#" * (2 << 20))
    assert got[0].startswith("<spec>: the file is larger than")


def test_a_directory_is_not_a_spec(tmp_path):
    with pytest.raises(SpecValidationError, match="cannot read the spec"):
        load_spec(tmp_path, RENDERERS)


# --- sizes ------------------------------------------------------------------------------------

def test_frame_range_over_the_limit_is_refused_without_listing_it():
    start = time.perf_counter()
    with pytest.raises(FrameCountError) as info:
        parse_frames("0-1000000000")
    assert time.perf_counter() - start < 0.5  # listing them took seconds and gigabytes
    assert (info.value.count, info.value.limit) == (1_000_000_001, MAX_FRAMES)
    assert str(info.value) == "frame range '0-1000000000': names 1000000001 frames, more than the limit of 1000000"
    assert len(parse_frames(f"0-{MAX_FRAMES - 1}")) == MAX_FRAMES
    with pytest.raises(FrameCountError, match="at least 1000001"):
        parse_frames(f"0-{MAX_FRAMES - 1},5-5")
    assert parse_frames("0-99", limit=100) == tuple(range(100))
    with pytest.raises(FrameCountError):
        parse_frames("0-100", limit=100)


def test_frame_ranges_that_name_nothing_or_huge_numbers():
    with pytest.raises(FrameRangeError, match="names no frames"):
        parse_frames("0-1000000000y1")  # step 1 leaves nothing: refused without walking the span
    with pytest.raises(FrameRangeError, match="up to 18 digits"):
        parse_frames("1" * 5000)


@pytest.mark.parametrize("old,new,message", [
    ("frames: 0-3", "frames: 0-1000000000",
     "frames: '0-1000000000' names 1000000001 frames, more than the limit of 1000000 frames per job"),
    ("mono: {width: 64, height: 36}", "mono: {width: 100000, height: 36}",
     "view.mono.width: must be at most 32768, got 100000"),
    ("mono: {width: 64, height: 36}", "fisheye: {size: 4096, supersample: 16}",
     "view.fisheye.supersample: 4096 pixels × supersample 16 = 65536 samples across, more than the limit of 32768"),
    ("mono: {width: 64, height: 36}", "equirect: {width: 4096, supersample: 1000}",
     "view.equirect.supersample: must be at most 16, got 1000"),
    ("mono: {width: 64, height: 36}", "cube: {face_size: 20000}", "view.cube.face_size: must be at most 16384, got 20000"),
    ("mono: {width: 64, height: 36}", "stereo: {width: 1920, height: 1080, fov: 60, eye_separation: 10, zero_parallax: 0.01}",
     "view.stereo.eye_separation: the widened eye would be"),
    ("  keyframes:", "  tweens: 1000000000\n  keyframes:", "camera.tweens: expected 0 to 100000 tweens, got 1000000000"),
    ("render:", "cluster: {local: {workers: 100000}}\nrender:", "cluster.local.workers: expected 1 to 1024 workers, got 100000"),
    ("render:", "execution: {retries: 1000000000}\nrender:", "execution.retries: expected 0 to 100, got 1000000000"),
    ("frames: 0-3", "frames: 0-199999\ncamera_hold_here",  # 200,000 frames × 6 cube faces
     "frames: 200000 frames × 6 views per frame (cube) make 1200000 render tasks, more than the limit of 1000000 per job"),
])
def test_sizes_are_bounded(tmp_path, old, new, message):
    text = GOOD.replace(old, new)
    if "camera_hold_here" in text:
        text = text.replace("\ncamera_hold_here", "").replace("  keyframes:", "  hold: true\n  keyframes:") \
                   .replace("mono: {width: 64, height: 36}", "cube: {face_size: 64}")
    got, f = load_problems(tmp_path, text.encode())
    assert any(g.startswith(message) for g in got), got


def test_tweens_over_a_long_script_are_bounded(tmp_path):
    (tmp_path / "long.tgs").write_text("".join(f"CamPos {i}, 0, 10\nFRend\n" for i in range(50)))
    text = GOOD.replace("frames: 0-3\n", "").split("camera:")[0] + \
        "camera:\n  tgs: long.tgs\n  tweens: 30000\nview:\n  mono: {width: 64, height: 36}\n"
    got, f = load_problems(tmp_path, text.encode())
    assert got == [f"camera.tweens: 50 script keyframes with 30000 tweens make a 1470050-frame path, more than the "
                   f"limit of 1000000 frames ({f}:7)"]


# --- frames beyond the camera path ----------------------------------------------------------

def test_frames_beyond_the_keyframes_are_a_problem(tmp_path):
    got, f = load_problems(tmp_path, GOOD.replace("frames: 0-3", "frames: 0-1799").encode())
    assert got == [f"frames: 1796 of the frames (4-1799) lie outside the camera path, which covers frames 0-3; they "
                   f"would render the same picture as its first or last frame (set camera: {{hold: true}} to allow "
                   f"that, or shorten frames) ({f}:3)"]
    held = GOOD.replace("frames: 0-3", "frames: 0-1799").replace("  keyframes:", "  hold: true\n  keyframes:")
    assert len(parse_spec(held, str(tmp_path / "job.yaml"), RENDERERS).frames) == 1800


def test_frames_beyond_a_script_path_name_its_range(tmp_path):
    (tmp_path / "fly.tgs").write_text("InitAnim \"f\", 1\n" + "".join(f"CamPos {i}, 0, 10\nFRend\n" for i in range(3)))
    text = GOOD.replace("frames: 0-3", "frames: 0-1799").split("camera:")[0] + \
        "camera:\n  tgs: fly.tgs\n  tweens: 9\nview:\n  mono: {width: 64, height: 36}\n"
    got, f = load_problems(tmp_path, text.encode())
    assert len(got) == 1 and got[0].startswith("frames: 1779 of the frames (0,22-1799) lie outside the camera path, "
                                               "which covers frames 1-21;")
    without = text.replace("frames: 0-1799\n", "")
    assert parse_spec(without, str(tmp_path / "job.yaml"), RENDERERS).frames == tuple(range(1, 22))


def test_a_still_camera_over_a_changing_terrain_needs_no_hold(tmp_path):
    import pathlib

    drift = pathlib.Path(__file__).resolve().parents[2] / "examples" / "drift.yaml"
    spec = load_spec(drift, RENDERERS)
    assert len(spec.camera.keyframes) == 1 and len(spec.frames) == 24 and spec.terrain.per_frame


def test_what_the_rig_makes_of_the_paths_fov_is_checked_by_validate(tmp_path):
    # The stereo crop widens each eye for the camera path's fov (the rig gives none): the widened
    # eye must fit the size limit too (was: found only when planning or rendering).
    text = GOOD.replace("heading: 45, pitch: -20}", "heading: 45, pitch: -20, fov: 40}") \
               .replace("mono: {width: 64, height: 36}", "stereo: {width: 4000, height: 36, eye_separation: 8, zero_parallax: 1}")
    got, f = load_problems(tmp_path, text.encode())
    assert len(got) == 1, got
    assert got[0].startswith("view.stereo: with the camera path's 40 degree field of view the L view is ")
    assert "more than the limit of 32768 a side" in got[0]
    fine = text.replace("eye_separation: 8", "eye_separation: 0.065")
    assert parse_spec(fine, str(tmp_path / "job.yaml"), RENDERERS).view.kind == "stereo"


def test_merge_keys_are_named(tmp_path):
    got, f = load_problems(tmp_path, (GOOD + "execution: &e {retries: 1}\ncluster:\n  <<: *e\n").encode())
    assert got == [f"<spec>: not valid YAML: merge keys (<<) are not allowed in a job spec ({f}:17)"]


def test_a_long_bad_value_is_not_echoed_whole(tmp_path):
    got, _ = load_problems(tmp_path, GOOD.replace("heading: 45", "heading: " + "n" * 100_000).encode())
    assert len(got) == 1 and len(got[0]) < 300 and "got 'nnnn" in got[0] and " ...'" in got[0]


@pytest.mark.parametrize("text,start", [
    (BOMB, "<spec>: refused: aliases expand this document to "),
    ("a: &a [*a]\n", "<spec>: refused: an alias refers to a list or mapping that contains it"),
    ("x: " + "[" * 5000 + "]" * 5000, f"<spec>: refused: nested deeper than {MAX_DEPTH} levels"),
    ("x: " + "[" * 100 + "]" * 100, f"<spec>: refused: nested deeper than {MAX_DEPTH} levels"),
    ("name: \x07\n", "<spec>: not valid YAML: the character '\\x07' (U+0007) is not allowed in YAML text"),
])
@pytest.mark.parametrize("c_loader", [True, False], ids=["libyaml", "pure-python"])
def test_both_yaml_loaders_refuse_alike(tmp_path, monkeypatch, text, start, c_loader):
    import yaml

    if not c_loader:
        monkeypatch.setattr(yaml, "CSafeLoader", None)
    elif getattr(yaml, "CSafeLoader", None) is None:
        pytest.skip("PyYAML without libyaml")
    got, f = load_problems(tmp_path, text.encode())
    assert len(got) == 1 and got[0].startswith(start) and f"({f}:" in got[0], got


def test_a_lone_surrogate_in_text_is_a_problem(tmp_path):
    with pytest.raises(SpecValidationError, match="U\\+D800"):
        parse_spec("name: a\ud800b\n", str(tmp_path / "job.yaml"), RENDERERS)
