"""A view with per-pixel rays (the ODS rigs' direct route) and a pinhole-only renderer (Terragen) is a spec
problem at validate time, naming the route that works, not a failure when the first frame renders."""
from __future__ import annotations

import pytest
import yaml
from click.testing import CliRunner

from farm.cli import cli
from farm.renderers import RENDERERS
from jobs.errors import SpecValidationError
from jobs.spec import parse_spec


def spec(tmp_path, view: dict, engine: str = "terragen") -> str:
    doc = {"name": "ods", "output": str(tmp_path / "out"), "frames": "0",
           "terrain": {"fbm": {"seed": 3, "size": 33, "cell": 30.0, "height": 400.0}},
           "camera": {"keyframes": [{"frame": 0, "position": [480.0, 480.0, 900.0], "fov": 70.0}]},
           "view": view, "render": {"engine": engine, "format": "png"}}
    if engine == "terragen":
        (tmp_path / "world.tgw").write_bytes(b"TERRAGEN")  # a world file to name (never run here)
        doc["render"]["world"] = str(tmp_path / "world.tgw")
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def problems(tmp_path, view: dict, engine: str = "terragen") -> list:
    path = spec(tmp_path, view, engine)
    try:
        parse_spec(open(path).read(), path, RENDERERS)
    except SpecValidationError as e:
        return e.problems
    return []


def test_terragen_with_direct_ods_rays_is_a_problem_at_the_method(tmp_path):
    got = problems(tmp_path, {"ods": {"width": 64}})
    assert [(p.path, "method: slit" in p.message, "terragen" in p.message) for p in got] == [
        ("view.ods.method", True, True)], got
    assert got[0].line is not None  # the YAML line of the method (here: the view, method being the default)
    assert problems(tmp_path, {"ods": {"width": 64, "method": "slit", "strips": 8, "bands": 1}}) == []
    assert problems(tmp_path, {"ods": {"width": 64}}, engine="builtin") == []


def test_terragen_with_an_ods_dome_master_is_a_problem_at_the_view(tmp_path):
    got = problems(tmp_path, {"ods_fisheye": {"size": 32}})
    assert [p.path for p in got] == ["view.ods_fisheye"] and "engine: builtin" in got[0].message, got
    assert problems(tmp_path, {"ods_fisheye": {"size": 32}}, engine="builtin") == []
    assert problems(tmp_path, {"fisheye": {"size": 32, "face_size": 16}}) == []  # pinhole faces: fine


def test_farm_validate_says_so_with_exit_2(tmp_path):
    res = CliRunner().invoke(cli, ["validate", spec(tmp_path, {"ods": {"width": 64}})])
    assert res.exit_code == 2 and "view.ods.method" in res.output and "Traceback" not in res.output, res.output
