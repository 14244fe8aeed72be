"""A job whose camera path is a real Terragen script (castle-game's, shipped in tests/tgs/data)."""
import math
from pathlib import Path

import pytest

from farm.renderers import RENDERERS
from jobs import SpecValidationError, parse_spec, plan

TESTS = Path(__file__).resolve().parents[1]
TGS = TESTS / "tgs" / "data" / "castle-game_sunset_background_render_script.tgs"
TER = TESTS / "data" / "sunset.ter"


def spec(tmp_path, extra=""):
    text = f"""\
name: castle
output: out
terrain:
  file: {{path: {TER}}}
camera:
  tgs: {TGS}
  tweens: 1
  interpolation: linear
view:
  mono: {{width: 32, height: 32}}
{extra}"""
    return parse_spec(text, str(tmp_path / "job.yaml"), RENDERERS)


def test_frames_default_to_the_scripts_keyframes_and_tweens(tmp_path):
    s = spec(tmp_path)
    # 6 FRends from InitAnim's start frame 1, one tween between each pair: frames 1..11
    assert s.frames == tuple(range(1, 12))
    g = plan(s)
    cams = {t.frame: t.params["camera"] for t in g if t.kind == "render"}
    # CamPos 128 128 0 in terrain units of the .ter's 30 m spacing
    assert cams[1].position == pytest.approx((128 * 30.0, 128 * 30.0, 0.0))
    # First view aims with TarPos 128 1000 0: due north, level; third (frame 5) due south.
    assert cams[1].heading % 360 == pytest.approx(0.0, abs=1e-6) and cams[1].pitch == pytest.approx(0.0, abs=1e-6)
    assert cams[5].heading % 360 == pytest.approx(180.0, abs=1e-6)
    assert cams[1].fov == pytest.approx(90.0)  # Zoom 1


def test_bad_script_is_a_spec_problem(tmp_path):
    bad = tmp_path / "bad.tgs"
    bad.write_text("CamPos 1, 2, three\nFRend\n")
    text = f"""\
name: x
terrain: {{fbm: {{size: 33}}}}
camera: {{tgs: {bad}}}
view: {{mono: {{width: 8, height: 8}}}}
"""
    with pytest.raises(SpecValidationError) as info:
        parse_spec(text, str(tmp_path / "job.yaml"), RENDERERS)
    message = str(info.value.problems[0])
    assert message.startswith("camera.tgs: ") and f"{bad}:1:" in message
