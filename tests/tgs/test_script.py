"""The script model: parsing real and hand-written scripts, state at each FRend, writing, round trips."""
from __future__ import annotations

import pickle
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tgs import (Blank, Command, Comment, FrameState, Script, TgsParseError, parse_script, read_script,
                 script_from_states)
from tgs.errors import ScriptWarning, TgsWriteError
from tgs.limits import MAX_FRAME_NUMBER, MAX_NUMBER
from tgs.script import COMMANDS, format_number

SAMPLES = Path(__file__).resolve().parent / "data"  # copies of shared/samples/tgs


def test_castle_sample_lines_and_states():
    s = read_script(SAMPLES / "castle-game_sunset_background_render_script.tgs")
    assert len(s.lines) == 40 and s.warnings == ()
    assert isinstance(s.lines[0], Comment) and s.lines[0].text.startswith(" SOURCE:")
    assert isinstance(s.lines[4], Blank)
    init = s.lines[5]
    assert init == Command("InitAnim", ("rendered_background", 1)) and init.line == 6
    states = s.states()
    assert [st.line for st in states] == [25, 27, 29, 31, 35, 39]
    # TarPos aims: +y north (0), -x west (270), -y (180), +x (90), straight down, straight up
    assert [st.heading for st in states[:4]] == [0.0, 270.0, 180.0, 90.0]
    assert all(st.pitch == 0.0 for st in states[:4])
    # a target straight below/above keeps the heading it had and pitches ±90
    assert (states[4].heading, states[4].pitch, states[4].bank) == (90.0, -90.0, 90.0)
    assert (states[5].heading, states[5].pitch, states[5].bank) == (90.0, 90.0, -90.0)
    assert states[0].target == (128.0, 1000.0, 0.0) and states[0].position == (128.0, 128.0, 0.0)
    assert states[0].cloud_pos == (0.0, 0.0) and states[0].cloud_vel == (0.0, 0.0)
    assert [st.frame for st in states] == [1, 2, 3, 4, 5, 6] and states[0].base == "rendered_background"


def test_quadropolis_sample_case_insensitive():
    s = read_script(SAMPLES / "quadropolis_2339_skybox_render.tgs")
    assert s.lines[-1].name == "FRend" and s.lines[-1].line == 17  # written "Frend"
    states = s.states()
    assert [(x.heading, x.pitch) for x in states] == [(0, 0), (180, 0), (90, 0), (270, 0), (270, -90), (270, 90)]
    assert states[0].base == "C:\\myskybox" and states[0].position is None


def test_studylib_fragment_has_no_frend():
    s = read_script(SAMPLES / "studylib_c4_skybox_fragment.tgs")
    assert s.states() == []
    assert s.commands == (Command("InitAnim", ("C:\\C4\\Import\\tga\\skybox\\skyRender", 1)),)
    assert len(s.comments) == 4


def test_separators_comments_and_unknown_commands():
    s = parse_script('campos 1,2 ,3 ; start\nDetail 0.5\n  ; indented\nCamPos,4,5,6\nFRend\n', "x.tgs")
    assert s.lines[0] == Command("CamPos", (1.0, 2.0, 3.0), " start")
    assert s.lines[1].name == "Detail" and not s.lines[1].known and s.lines[1].raw == "Detail 0.5"
    assert s.warnings == (ScriptWarning("unknown command 'Detail' kept verbatim", "x.tgs", 2),)
    assert str(s.warnings[0]) == "x.tgs:2: unknown command 'Detail' kept verbatim"
    assert s.lines[2] == Comment(" indented")
    assert s.states()[0].position == (4.0, 5.0, 6.0)
    text = s.to_text()
    assert text.split("\r\n")[:4] == ["CamPos 1, 2, 3 ; start", "Detail 0.5", "; indented", "CamPos 4, 5, 6"]
    assert "\n" not in text.replace("\r\n", "")


def test_tarpos_and_angles_conversion():
    s = parse_script("CamPos 10 10 0\nTarPos 10 20 10\nFRend\nCamPos 10 0 0\nFRend\nCamH 45\nFRend\n"
                     "CamPos 0 0 0\nFRend\nTarPos -1 -1 0\nFRend\n")
    a, b, c, d, e = s.states()
    assert (a.heading, a.pitch) == pytest.approx((0.0, 45.0))
    # the target stays put when the camera moves: re-aimed at (10, 20, 10) from (10, 0, 0)
    assert b.pitch == pytest.approx(26.56505117707799) and b.heading == pytest.approx(0.0)
    # CamH switches to aiming by angles; the pitch stays
    assert c.target is None and (c.heading, c.pitch) == pytest.approx((45.0, 26.56505117707799))
    assert d.heading == 45.0  # the camera moved, no target: angles unchanged
    assert e.heading == pytest.approx(225.0) and e.pitch == pytest.approx(0.0)


def test_camstate_and_initanim_numbering():
    s = parse_script('FRend\nInitAnim "a", 10\nCamState 1 2 3 40 -5 2 2 1.5\nFRend\nFRend\nInitAnim "b" 3\nFRend\n')
    f = s.states()
    assert [(x.frame, x.base) for x in f] == [(1, None), (10, "a"), (11, "a"), (3, "b")]
    assert f[1].position == (1.0, 2.0, 3.0) and (f[1].heading, f[1].pitch, f[1].bank) == (40.0, -5.0, 2.0)
    assert (f[1].zoom, f[1].exposure) == (2.0, 1.5)


@pytest.mark.parametrize("line, message", [
    ("CamPos 1 2", "CamPos expects 3 argument(s) (a number, a number, a number), got 2"),
    ("CamH north", "CamH argument 1: expected a number, got 'north'"),
    ("CamH nan", "CamH argument 1: expected a number, got 'nan'"),
    ("CamH 1_0", "CamH argument 1: expected a number, got '1_0'"),
    ("Zoom 1e999", "Zoom argument 1: expected a finite number, got '1e999'"),
    ('CamH "10"', "CamH argument 1: expected a number, got '10'"),
    ("FRend 3", "FRend expects 0 argument(s) (no arguments), got 1"),
    ('InitAnim "x", 1.5', "InitAnim argument 2: expected an integer frame number, got '1.5'"),
    ('InitAnim "x', "unterminated string: expected a closing double quote"),
    ('"CamH" 3', 'expected a command name, got the string "CamH"'),
    (", , ;", "expected a command name, got ', , ;'"),
])
def test_bad_lines(line, message):
    with pytest.raises(TgsParseError) as e:
        parse_script(f"; ok\r\n{line}\r\nFRend\r\n", "bad.tgs")
    assert str(e.value) == f"bad.tgs:2: {message}"
    assert (e.value.file, e.value.line, e.value.message) == ("bad.tgs", 2, message)
    again = pickle.loads(pickle.dumps(e.value))
    assert type(again) is TgsParseError and str(again) == str(e.value)


def test_write_is_crlf_and_atomic(tmp_path):
    s = parse_script("; hello\nCamPos 1 2 3\nFRend\n")
    p = tmp_path / "o.tgs"
    s.write(p)
    assert p.read_bytes() == b"; hello\r\nCamPos 1, 2, 3\r\nFRend\r\n"
    assert [x.name for x in tmp_path.iterdir()] == ["o.tgs"]
    s.write(tmp_path / "new-dir" / "o.tgs")  # the one atomic writer makes missing folders
    assert (tmp_path / "new-dir" / "o.tgs").read_bytes() == p.read_bytes()
    (tmp_path / "a-dir.tgs").mkdir()
    with pytest.raises(TgsWriteError, match="cannot write") as exc:
        s.write(tmp_path / "a-dir.tgs")
    assert exc.value.file == str(tmp_path / "a-dir.tgs")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a-dir.tgs", "new-dir", "o.tgs"]  # no temporary left
    with pytest.raises(TgsWriteError, match="quotes"):
        Script((Command("InitAnim", ('a"b', 1)),)).to_text()


def test_format_number_round_trips():
    for x in (0.1, 1 / 3, -2.5e-7, 1e22, 123456789.123, -0.0, 5e-324):
        assert float(format_number(x)) == x and "e" not in format_number(x)


# ---- hypothesis round trips -------------------------------------------------------------------------

finite = st.floats(-MAX_NUMBER, MAX_NUMBER, allow_nan=False, allow_infinity=False, width=64)
no_eol = st.text(st.characters(blacklist_characters="\r\n", blacklist_categories=("Cs",)), max_size=20)
path_text = st.text(st.characters(blacklist_characters='"\r\n', blacklist_categories=("Cs",)), max_size=20)


@st.composite
def commands(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    kinds, required = COMMANDS[name]
    n = draw(st.integers(required, len(kinds)))
    args = []
    for k in kinds[:n]:
        args.append(draw(path_text) if k == "s" else draw(st.integers(0, MAX_FRAME_NUMBER)) if k == "i" else draw(finite))
    comment = draw(st.none() | no_eol)
    return Command(name, tuple(args), comment)


unknown = st.builds(lambda w, rest: Command(w, (), None, raw=(w + " " + rest).strip()),
                    st.text(string.ascii_letters, min_size=1, max_size=8).filter(
                        lambda w: w.lower() not in {c.lower() for c in COMMANDS}),
                    st.text(string.ascii_letters + string.digits + " ,.-", max_size=12))
lines = st.lists(st.one_of(commands(), st.builds(Comment, no_eol), st.just(Blank()), unknown), max_size=25)


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(lines)
def test_write_read_round_trip(items):
    script = Script(tuple(items))
    back = parse_script(script.to_text(), "rt.tgs")
    assert back.lines == script.lines
    assert back.states() == script.states()
    assert len(back.warnings) == sum(1 for x in items if isinstance(x, Command) and not x.known)
    assert parse_script(back.to_text()).to_text() == back.to_text()


angle = st.floats(-720, 720, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)
pair = st.tuples(finite, finite)


@st.composite
def state_lists(draw):
    n = draw(st.integers(1, 8))
    opt = {name: draw(st.booleans()) for name in ("exposure", "sun", "cloud_pos", "cloud_vel")}
    frame = draw(st.integers(0, 50))
    out = []
    for _ in range(n):
        frame = frame + 1 if draw(st.booleans()) else draw(st.integers(0, 500))
        out.append(FrameState(
            frame=frame, base=draw(st.sampled_from(["a", "b.", "C:\\x y\\z"])), position=draw(vec3),
            heading=draw(angle), pitch=draw(st.floats(-90, 90)), bank=draw(angle),
            zoom=draw(st.floats(0.01, 100)), exposure=draw(finite) if opt["exposure"] else None,
            sun=draw(pair) if opt["sun"] else None, cloud_pos=draw(pair) if opt["cloud_pos"] else None,
            cloud_vel=draw(pair) if opt["cloud_vel"] else None))
    return out


@settings(max_examples=150, deadline=None)
@given(state_lists())
def test_states_to_script_and_back(states):
    script = script_from_states(states, header=["generated"])
    back = parse_script(script.to_text())
    assert back.states() == states
    assert back.lines[0] == Comment("generated")


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e3, 1e3),
                          st.floats(0, 359.9), st.floats(-89, 89)), min_size=1, max_size=6))
def test_target_aiming_round_trip(rows):
    states = [FrameState(frame=i + 1, base="t", position=(x, y, z), heading=h, pitch=p)
              for i, (x, y, z, h, p) in enumerate(rows)]
    back = parse_script(script_from_states(states, aim="target").to_text()).states()
    for a, b in zip(states, back):
        dh = (a.heading - b.heading + 180.0) % 360.0 - 180.0
        assert abs(dh) < 1e-6 and b.pitch == pytest.approx(a.pitch, abs=1e-6)
        assert b.target is not None and b.position == a.position


def test_script_from_states_refuses_an_unknown_aim_with_a_tgs_error():
    from tgs import TgsError

    with pytest.raises(TgsError, match="aim must be 'angles' or 'target', got 'north'"):
        script_from_states([FrameState(frame=1)], aim="north")
