"""Job-spec terrain sources: registry, documented fields, builds, validation."""
from __future__ import annotations

from pathlib import Path

import dataclasses
import typing

import numpy as np
import pytest

import terrain
from terrain import ERODERS, SOURCES, DiamondSquareSource, FbmSource, FileSource, Heightfield, RidgedSource, fbm, write_heightfield

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


def test_registry():
    assert SOURCES["fbm"] is FbmSource and SOURCES["ridged"] is RidgedSource
    assert SOURCES["diamond_square"] is DiamondSquareSource and SOURCES["file"] is FileSource
    from projections.registry import Registry

    assert isinstance(SOURCES, Registry) and isinstance(ERODERS, Registry) and terrain.ERODERS is ERODERS


@pytest.mark.parametrize("cls", sorted(set(SOURCES.values()) & {FbmSource, RidgedSource, DiamondSquareSource, FileSource}, key=str))
def test_every_field_documented_and_typed(cls):
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    assert cls.per_frame is False and "per_frame" not in {f.name for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
        assert f.name in hints


@pytest.mark.parametrize("cls", [FbmSource, RidgedSource, DiamondSquareSource])
def test_generated_sources_scale_to_height_and_base(cls):
    src = cls(seed=3, size=65, rows=33, cell=20.0, height=750.0, base=-100.0)
    assert src.validate() == []
    hf = src.build()
    assert isinstance(hf, Heightfield) and hf.shape == (33, 65) and hf.spacing == 20.0
    lo, hi = hf.height_range()
    assert lo == pytest.approx(-100.0, abs=1e-3) and hi == pytest.approx(650.0, abs=1e-3)
    assert np.array_equal(hf.heights, cls(seed=3, size=65, rows=33, cell=20.0, height=750.0, base=-100.0).build().heights)
    assert not np.array_equal(hf.heights, cls(seed=4, size=65, rows=33, cell=20.0, height=750.0, base=-100.0).build().heights)


def test_fbm_scale_is_metres():
    hf = FbmSource(seed=1, size=50, cell=25.0, scale=2000.0, octaves=3, height=1.0).build()
    z = fbm(50, 1, octaves=3, scale=80.0)  # 2000 m / 25 m = 80 cells
    assert np.allclose(hf.heights, (z - z.min()) / (z.max() - z.min()), atol=1e-5)


def test_validate_reports_every_problem():
    problems = dict(FbmSource(size=1, cell=0, octaves=0, lacunarity=0.5, gain=2.0, scale=0).validate())
    assert set(problems) == {"size", "cell", "octaves", "lacunarity", "gain", "scale"}
    assert "ridge_gain" in dict(RidgedSource(ridge_gain=-1).validate())
    assert "gain" in dict(DiamondSquareSource(gain=0).validate())


def test_file_source(tmp_path):
    src = FileSource(path=SUNSET)
    assert src.validate() == [] and src.inputs() == (SUNSET,) and src.spacing_hint() == 30.0
    hf = src.build()
    assert hf.shape == (257, 257) and hf.spacing == 30.0
    assert FileSource(path=SUNSET, spacing=10.0).build().spacing == 10.0
    assert FileSource(path=SUNSET, spacing=10.0).spacing_hint() == 10.0
    assert dict(FileSource(path=str(tmp_path / "x.ter")).validate())["path"].startswith("no such file")
    assert "unknown heightfield extension" in dict(FileSource(path="a.jpg").validate())["path"]
    assert "spacing" in dict(FileSource(path=SUNSET, spacing=-1.0).validate())
    # a 16-bit image from another tool, range given in the spec
    from projections.imageio import write_image

    p = tmp_path / "h.png"
    write_image(p, np.array([[0, 65535], [0, 0]], np.uint16), channels=("Y",), bits=16)
    hf = FileSource(path=str(p), height_range=(100.0, 300.0)).build()
    assert hf.height_range() == (100.0, 300.0)
    write_heightfield(tmp_path / "a.r16", hf)
    assert FileSource(path=str(tmp_path / "a.r16")).inputs() == (str(tmp_path / "a.r16"), str(tmp_path / "a.r16.json"))


def test_path_field_marked_for_the_loader():
    f = {f.name: f for f in dataclasses.fields(FileSource)}["path"]
    assert f.metadata["path"] is True and f.default is dataclasses.MISSING


def test_sources_load_through_the_job_spec(tmp_path):
    """The lead's generic loader builds these dataclasses; a relative path resolves from the spec file."""
    spec_mod = pytest.importorskip("jobs.spec")
    import shutil


    @dataclasses.dataclass(frozen=True)
    class _Settings:  # stands in for the builtin renderer's settings (only parsed, never run)
        samples: int = dataclasses.field(default=1, metadata={"doc": "samples"})

    RENDERERS = {"builtin": _Settings}
    base = "name: t\noutput: out\nframes: 0-1\n"
    rest = ("\n  keyframes:\n    - {frame: 0, position: [800, 900, 1900], heading: 40, fov: 70}\n"
            "    - {frame: 1, position: [900, 900, 1900], heading: 40, fov: 70}\n"
            "view:\n  mono: {width: 32, height: 16}\nrender:\n  engine: builtin\n  format: png\n")
    (tmp_path / "data").mkdir()
    shutil.copy(SUNSET, tmp_path / "data" / "sunset.ter")
    text = base + "terrain:\n  file: {path: data/sunset.ter, spacing: 30}\n\ncamera:" + rest
    spec = spec_mod.parse_spec(text, str(tmp_path / "s.yaml"), RENDERERS)
    src = spec.terrain.source
    assert isinstance(src, FileSource) and src.path == str(tmp_path / "data" / "sunset.ter")
    assert src.build().shape == (257, 257)
    text = base + "terrain:\n  fbm: {seed: 2, size: 65, octaves: 4}\n\ncamera:" + rest
    spec = spec_mod.parse_spec(text, str(tmp_path / "s.yaml"), RENDERERS)
    assert spec.terrain.source == FbmSource(seed=2, size=65, octaves=4)


def test_morph_and_sketch_sources_report_bad_values_instead_of_raising(tmp_path):
    from terrain.morph_sources import MorphSource, SketchCamera, SketchSource

    fields = lambda src: sorted({f for f, _ in src.validate()})  # noqa: E731
    assert fields(MorphSource(from_=1, to=2, lines=((1, 2), (3,)))) == ["lines"]  # ragged: was a bare ValueError
    assert fields(MorphSource(from_=1, to=2, lines=((((0, 0), (1e300, 0)), ((0, 0), (1, 0))),))) == ["lines"]
    assert fields(MorphSource(from_=1, to=2, size=100_000_000)) == ["size"]  # was 80 PB asked of numpy
    assert fields(MorphSource(from_=1, to=2, a=float("inf"), p=float("nan"))) == ["a", "p"]
    cam = SketchCamera(position=(0.0, 0.0, 50.0), fov=500.0)
    assert fields(SketchSource(camera=cam, size=257)) == ["camera.fov"]
    cut = tmp_path / "cut.ter"
    cut.write_bytes(open(SUNSET, "rb").read()[:3000])
    problems = MorphSource(from_=str(cut), to=2).validate()
    assert [f for f, _ in problems] == ["from_"] and "truncated" in problems[0][1]
    assert [f for f, _ in SketchSource(camera=SketchCamera((0.0, 0.0, 50.0)), base=str(cut)).validate()] == ["base"]
