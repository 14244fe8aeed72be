"""The combination matrix: job specs generated from the registries, each validated, planned and run for real.

Every terrain source (``terrain.SOURCES``) with and without each eroder
(``terrain.ERODERS``), every rig (``projections.RIGS``, and each value of a
rig's choice fields, such as stereo's method), every output format
(``jobs.spec.IMAGE_EXTENSIONS``, described by ``projections.imageio.OUTPUT_FORMATS``)
with each of its pass choices, builtin renderer, tiny sizes. The cases are a
covering design rather than the whole product: every source × eroder choice
appears at least once, and every rig × format × pass choice at least once. Each
case goes through ``parse_spec`` (validate), ``plan`` and ``farm.execute`` on one
real LocalCluster shared by the module, and every delivered file must decode as
what its format promises: channels, bit depth, size, PIL opens PNG and TIFF,
a dome's alpha is its circle.

A new source, eroder, rig or format enters the matrix by being registered. A
source whose spec needs files (``file``, ``points``, ``morph``, ``sketch``) gets them
from ``INPUTS``; a new one that needs files fails here until it has a maker.
"""
from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
import yaml

import projections
import terrain
from farm.cluster import open_client
from farm.executor import execute
from farm.renderers import RENDERERS
from jobs import plan
from jobs.errors import SpecValidationError
from jobs.schema import yaml_key
from jobs.spec import IMAGE_EXTENSIONS, ClusterSection, LocalClusterSection, parse_spec
from projections.imageio import DEFAULT_PASSES, OUTPUT_FORMATS, PASSES, frame_channels, image_format, pass_problems, read_image

DATA = Path(__file__).parent / "data"

# Small values for fields of these names, wherever a registered class has them (a new entry shrinks too).
TERRAIN_TINY = {"size": 33, "octaves": 4}
ERODER_TINY = {"iterations": 3, "droplets": 200, "max_steps": 10, "steps": 10}
RIG_TINY = {"width": 32, "height": 16, "size": 32, "face_size": 16, "eye_separation": 0.5, "zero_parallax": 2.0}

KEYFRAMES = [
    {"frame": 0, "position": [480.0, -300.0, 2200.0], "heading": 10.0, "pitch": -55.0, "fov": 70.0},
    {"frame": 1, "position": [520.0, -250.0, 2150.0], "heading": 15.0, "pitch": -50.0, "fov": 70.0},
]


# ---------------------------------------------------------------- inputs of the sources that read files

def _tiny_ter(tmp: Path) -> str:
    path = tmp / "tiny.ter"
    if not path.exists():
        terrain.write_heightfield(str(path), terrain.FbmSource(seed=4, size=33, cell=30.0, height=600.0).build())
    return str(path)


def _points(tmp: Path) -> dict:
    from terrain.points import SpotHeights, write_spot_heights

    rng = np.random.default_rng(3)
    xy = rng.uniform(0.0, 960.0, (400, 2))
    z = 300.0 * np.sin(xy[:, 0] / 200.0) * np.cos(xy[:, 1] / 250.0)
    path = tmp / "survey.xyz"
    write_spot_heights(str(path), SpotHeights.from_arrays(xy[:, 0], xy[:, 1], z))
    return {"path": str(path), "spacing": 30.0}


def _sketch(tmp: Path) -> dict:
    strokes = tmp / "strokes.yaml"
    strokes.write_text("strokes:\n  - {mode: mountain, points: [[70, 120], [160, 40], [240, 120]]}\n")
    return {"camera": {"position": [480.0, -300.0, 80.0], "heading": 0.0, "pitch": -3.0, "fov": 60.0,
                       "width": 320, "height": 180},
            "strokes": str(strokes), "cell": 30.0}


def _dem(tmp: Path) -> dict:
    """A small lon/lat GeoTIFF of 3″ cells from 0°N 0°E (reprojected to UTM 31N by the dem source): the
    unreferenced terrains' local metres in EPSG:3857 of _features_gpkg land on it too."""
    import rasterio
    from rasterio.transform import from_origin

    path = tmp / "dem.tif"
    if not path.exists():
        z = 400 + 300 * np.sin(np.arange(48)[:, None] / 7.0) * np.cos(np.arange(48)[None, :] / 9.0)
        with rasterio.open(path, "w", driver="GTiff", width=48, height=48, count=1, dtype="float32", crs="EPSG:4326",
                           transform=from_origin(0.0, 0.04, 1 / 1200, 1 / 1200)) as ds:
            ds.write(z.astype(np.float32), 1)
    return {"path": str(path)}


INPUTS: dict[str, typing.Callable[[Path], dict]] = {
    "dem": _dem,
    "file": lambda tmp: {"path": str(DATA / "sunset.ter")},  # a real Terragen file (castle-game), 257×257
    "points": _points,
    "morph": lambda tmp: {"from": _tiny_ter(tmp), "to": 7, "cell": 30.0},
    "sketch": _sketch,
}


def _fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _tiny(cls, table: dict) -> dict:
    """The values of ``table`` for the fields ``cls`` has, under their YAML keys."""
    return {yaml_key(f): table[f.name] for f in dataclasses.fields(cls) if f.name in table}


def _required(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]


def source_config(name: str, tmp: Path) -> dict:
    cls = terrain.SOURCES[name]
    config = _tiny(cls, TERRAIN_TINY)
    if name in INPUTS:
        config.update(INPUTS[name](tmp))
    elif _required(cls):
        pytest.fail(f"terrain source {name!r} needs {', '.join(_required(cls))}: give it tiny inputs in "
                    f"tests/test_matrix.py's INPUTS")
    return config


# ---------------------------------------------------------------- the cases

def rig_variants() -> list[tuple[str, str, dict]]:
    """(label, rig, config): every rig at tiny sizes, and again for each other value of its choice fields."""
    out = []
    for name, cls in projections.RIGS.items():
        base = _tiny(cls, RIG_TINY)
        out.append((name, name, base))
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if typing.get_origin(hints.get(f.name)) is typing.Literal:
                for value in typing.get_args(hints[f.name]):
                    if value != f.default:
                        out.append((f"{name}-{f.name}={value}", name, {**base, yaml_key(f): value}))
    return out


def pass_choices(fmt: str) -> list[tuple[str, ...] | None]:
    """None (the default), colour alone, and the most the format holds (each matte once where it has one)."""
    f = OUTPUT_FORMATS[fmt]
    most, mattes = [], 0
    for p in f.passes:
        if p in ("alpha", "coverage"):
            if mattes == f.mattes:
                continue
            mattes += 1
        most.append(p)
    choices = [None, ("rgb",), tuple(most)]
    if f.mattes == 1:  # the terrain matte as the one alpha channel
        choices.append(("rgb", "coverage"))
    return [c for c in dict.fromkeys(choices) if c != DEFAULT_PASSES]  # the default is None's


def output_choices() -> list[tuple[str, tuple[str, ...] | None]]:
    return [(fmt, passes) for fmt in IMAGE_EXTENSIONS for passes in pass_choices(fmt)]


def terrain_choices() -> list[tuple[str, str | None]]:
    return [(s, e) for s in terrain.SOURCES for e in [None, *terrain.ERODERS]]


def _features_gpkg(tmp: Path) -> str:
    """A road, a lake and a labelled peak in EPSG:3857 whose coordinates are an unreferenced terrain's local metres."""
    import pyogrio.raw
    import shapely

    path = tmp / "features.gpkg"
    for layer, geom, kind in (("roads", shapely.LineString([(0, 300), (960, 500)]), "LineString"),
                              ("lakes", shapely.Polygon([(300, 300), (600, 300), (600, 600)]), "Polygon"),
                              ("peaks", shapely.Point(480, 480), "Point")):
        pyogrio.raw.write(str(path), np.array([shapely.to_wkb(geom)], dtype=object), [np.array([layer], dtype=object)],
                          fields=["name"], layer=layer, driver="GPKG", crs="EPSG:3857", geometry_type=kind,
                          append=path.exists())
    return str(path)


# The builtin renderer's styles and drawings (render.style, overlays, …), dealt out over the cases in turn.
RENDER_OPTIONS: list[typing.Callable[[Path], dict]] = [
    lambda tmp: {},
    lambda tmp: {"style": {"hypsometric": {"ramp": "gist_earth", "legend": True},
                           "contours": {"interval": 50.0, "bands": True}}},
    lambda tmp: {"style": {"terrace": 40.0, "contours": {"interval": 40.0}}, "earth_curvature": True},
    lambda tmp: {"style": {"mesh": {"draw": "wireframe", "level": 2}}, "show_filled": True},
    lambda tmp: {"style": {"mesh": {"draw": "flat", "level": 2}}},
    lambda tmp: {"overlays": [{"path": _features_gpkg(tmp), "style": {"label": "name", "width": 2.0}}]},
    lambda tmp: {"detail": {"amplitude": 3.0}},  # sub-cell detail (farm/renderers/builtin/detail.py)
    lambda tmp: {"clouds": {"coverage": 0.5, "height": 600.0, "scale": 300.0}},  # a cloud deck (clouds.py)
    lambda tmp: {"shutter": 0.5, "samples": 3},  # motion blur: the camera moves over the keyframes (spec_text)
]


@dataclasses.dataclass(frozen=True)
class Case:
    source: str
    eroder: str | None
    rig_label: str
    rig: str
    rig_config: tuple
    fmt: str
    passes: tuple[str, ...] | None
    render: int = 0  # which RENDER_OPTIONS

    @property
    def id(self) -> str:
        passes = "+".join(self.passes) if self.passes else "default"
        style = f"/render{self.render}" if self.render else ""
        return f"{self.source}{'+' + self.eroder if self.eroder else ''}/{self.rig_label}/{self.fmt}-{passes}{style}"


def cases() -> list[Case]:
    """Every rig × format × pass choice once, with the terrain choices dealt out in turn (each at least once)."""
    outputs = [(r, o) for r in rig_variants() for o in output_choices()]
    terrains = terrain_choices()
    n = max(len(outputs), len(terrains))
    out = []
    for i in range(n):
        (label, rig, config), (fmt, passes) = outputs[i % len(outputs)]
        source, eroder = terrains[i % len(terrains)]
        out.append(Case(source, eroder, label, rig, tuple(sorted(config.items())), fmt, passes,
                        (i + i // len(RENDER_OPTIONS)) % len(RENDER_OPTIONS)))
    return out


CASES = cases()


def spec_text(case: Case, tmp: Path) -> str:
    per_frame = getattr(terrain.SOURCES[case.source], "per_frame", False)
    render = RENDER_OPTIONS[case.render](tmp)
    doc = {
        "name": "m",
        "output": str(tmp / "out"),
        "frames": "0-1" if per_frame else "0",  # a per-frame source builds a terrain for each frame
        "terrain": {case.source: source_config(case.source, tmp)},
        "camera": {"keyframes": KEYFRAMES if per_frame or render.get("shutter") else KEYFRAMES[:1]},  # blur: a move
        "view": {case.rig: dict(case.rig_config)},
        "render": {"engine": "builtin", "format": case.fmt, "samples": 1, **render},
        "execution": {"retries": 0},
    }
    if case.eroder:
        doc["terrain"]["erode"] = [{case.eroder: _tiny(terrain.ERODERS[case.eroder], ERODER_TINY)}]
    if case.passes is not None:
        doc["render"]["passes"] = list(case.passes)
    return yaml.safe_dump(doc, sort_keys=False)


# ---------------------------------------------------------------- what a delivered file must be

def check_frame(path: str, fmt: str, passes: tuple[str, ...], expect, rig: str) -> None:
    from PIL import Image as PILImage

    f = OUTPUT_FORMATS[fmt]
    assert path.endswith(f.extension), path
    img = read_image(path)
    h, w, c = img.pixels.shape
    if expect is not None:
        assert (w, h) == tuple(expect), f"{path}: {w}x{h}, expected {expect}"
    assert img.channels == frame_channels(fmt, passes), f"{path}: {img.channels}"
    stored = image_format(path)
    if f.bits is None:
        assert stored == "float", f"{path}: {stored}"
    else:
        assert stored == f"uint{f.bits}", f"{path}: {stored}"
        with PILImage.open(path) as im:
            im.load()
            assert im.size == (w, h) and im.mode == ("RGBA" if c == 4 else "RGB"), (path, im.mode)
            if fmt == "tiff":
                assert set(np.atleast_1d(im.tag_v2[258])) == {16}
    assert np.isfinite(img.pixels[..., :3]).all() if "rgb" in passes else True
    if "alpha" in passes:
        a = img.channel("A")
        from projections.proj import PROJECTIONS

        if rig == "fisheye":  # the dome's circle: out in the corners, in at the centre
            assert a[0, 0] == 0.0 and a[h // 2, w // 2] == 1.0 and 0.6 < a.mean() < 0.9, path
        elif PROJECTIONS[rig].outside if rig in PROJECTIONS else getattr(projections.RIGS[rig], "outside", False):
            # a circle that may overfill the frame (a projection's, or a rig's own: the ODS dome master's)
            assert np.all((a >= 0.0) & (a <= 1.0)) and (a == 1.0).any(), path
        else:
            assert np.all(a == 1.0), f"{path}: a {rig} frame fills its frame"
    if "coverage" in passes and f.bits is None:
        cov = img.channel("coverage")
        assert np.all((cov >= 0.0) & (cov <= 1.0)), path


# ---------------------------------------------------------------- tests

@pytest.fixture(scope="module")
def client():
    with open_client(ClusterSection(local=LocalClusterSection(workers=2, threads=1))) as c:
        yield c


def test_the_design_covers_every_registered_combination():
    got_terrain = {(c.source, c.eroder) for c in CASES}
    assert got_terrain == set(terrain_choices())
    got_output = {(c.rig_label, c.fmt, c.passes) for c in CASES}
    assert got_output == {(label, fmt, p) for label, _, _ in rig_variants() for fmt, p in output_choices()}
    assert {c.rig for c in CASES} == set(projections.RIGS) and {"mono", "stereo"} <= set(projections.RIGS)
    assert set(IMAGE_EXTENSIONS) == set(OUTPUT_FORMATS)  # every spec format has a layout, and no other
    assert len(CASES) == max(len(got_terrain), len(got_output))
    assert {c.render for c in CASES} == set(range(len(RENDER_OPTIONS)))


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case_validates_plans_runs_and_delivers_what_the_format_promises(case, tmp_path, client):
    path = tmp_path / "job.yaml"
    path.write_text(spec_text(case, tmp_path))
    spec = parse_spec(path.read_text(), str(path), RENDERERS)
    passes = case.passes or spec.render.passes
    graph = plan(spec)
    result = execute(graph, spec.output, spec.cluster, retries=0, progress=False, client=client)
    assert result.ok, result.errors
    delivered = [t for t in graph.tasks if not t.intermediate]
    assert delivered
    for t in delivered:
        for rel in t.outputs:
            check_frame(os.path.join(spec.output, rel), case.fmt, tuple(passes), t.expect, case.rig)


def _refused() -> list[tuple[str, tuple[str, ...]]]:
    """For every format, each pass it cannot hold beside rgb, and both mattes where it has one."""
    out = []
    for fmt, f in OUTPUT_FORMATS.items():
        out += [(fmt, ("rgb", p)) for p in PASSES if p not in f.passes]
        if f.mattes < 2:
            out.append((fmt, ("rgb", "alpha", "coverage")))
        if f.needs_rgb:
            out.append((fmt, ("alpha",)))
    out.append(("exr", ("rgb", "dpeth")))
    return out


@pytest.mark.parametrize("fmt,passes", _refused(), ids=[f"{f}-{'+'.join(p)}" for f, p in _refused()])
def test_validate_refuses_what_the_format_cannot_hold(tmp_path, fmt, passes):
    case = Case("fbm", None, "fisheye", "fisheye", tuple(sorted(_tiny(projections.RIGS["fisheye"], RIG_TINY).items())),
                fmt, passes)
    path = tmp_path / "job.yaml"
    path.write_text(spec_text(case, tmp_path))
    with pytest.raises(SpecValidationError) as info:
        parse_spec(path.read_text(), str(path), RENDERERS)
    text = str(info.value)
    assert "render.passes" in text and f"{path}:" in text, text
    assert pass_problems(fmt, passes) and all(p in text for p in pass_problems(fmt, passes))
    assert not (tmp_path / "out").exists()


def test_cli_validate_names_the_pass_and_the_line(tmp_path):
    case = Case("fbm", None, "mono", "mono", (("height", 16), ("width", 32)), "png", ("rgb", "depth"))
    path = tmp_path / "job.yaml"
    path.write_text(spec_text(case, tmp_path))
    line = next(i for i, l in enumerate(path.read_text().splitlines(), 1) if l.strip().startswith("passes"))
    from click.testing import CliRunner

    from farm.cli import cli

    run = CliRunner().invoke(cli, ["validate", str(path)])  # in this process: the real command, without the imports
    assert run.exit_code == 2 and isinstance(run.exception, SystemExit) and "Traceback" not in run.output, run.output
    assert "render.passes: png cannot hold the depth pass" in run.output and f"{path}:{line}" in run.output


def test_erode_with_every_eroder_through_farm_run(tmp_path, client):
    """Before the fix every spec with erode: failed in its terrain task ('dictionary update sequence')."""
    eroders = [{name: _tiny(cls, ERODER_TINY)} for name, cls in terrain.ERODERS.items()]
    doc = {"name": "e", "output": "out", "frames": "0",
           "terrain": {"fbm": {"seed": 3, "size": 33, "cell": 30.0, "height": 600.0}, "erode": eroders},
           "camera": {"keyframes": KEYFRAMES[:1]}, "view": {"mono": {"width": 24, "height": 16}},
           "render": {"format": "png"}}
    path = tmp_path / "e.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    address = client.scheduler.address
    run = subprocess.run([sys.executable, "-m", "farm.cli", "run", str(path), "--scheduler", address, "--no-progress",
                          "--retries", "0"], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    eroded = terrain.read_heightfield(str(tmp_path / "out" / "terrain" / "e.exr"))
    plain = terrain.FbmSource(seed=3, size=33, cell=30.0, height=600.0).build()
    assert eroded.shape == plain.shape and not np.array_equal(eroded.heights, plain.heights)
    check_frame(str(tmp_path / "out" / "e.0000.png"), "png", ("rgb", "alpha"), (24, 16), "mono")


@pytest.mark.parametrize("render,problem", [
    ({"format": "png", "alpha": True}, "render.alpha: a job chooses its channels with render.passes"),
    ({"format": "exr", "passes": "rgb"}, "render.passes: expected a list of pass names"),
    ({"format": "tiff", "passes": []}, "render.passes: expected at least one pass"),
])
def test_validate_names_other_pass_mistakes(tmp_path, render, problem):
    case = Case("fbm", None, "mono", "mono", (("height", 16), ("width", 32)), "exr", None)
    doc = yaml.safe_load(spec_text(case, tmp_path))
    doc["render"] = {"engine": "builtin", **render}
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(SpecValidationError, match=problem.replace("(", r"\(")):
        parse_spec(path.read_text(), str(path), RENDERERS)
