"""Render styles of the built-in renderer against independent truth: contours on a known slope, terraces,
the tint's colours from matplotlib, the Earth's curvature from the circle's geometry, the LOD mesh, the orthophoto."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from farm.renderers import BuiltinRenderer, render_heightfield
from farm.renderers.builtin.scene import EARTH_RADIUS, terraced
from farm.renderers.builtin.styles import Contours, Hypsometric, MeshStyle, Style, legend_image, ramp_colours
from projections.camera import Camera
from terrain.geo.features import srgb_to_linear
from terrain.heightfield import Heightfield

FAST = BuiltinRenderer(shadows=False, haze_distance=None, surroundings="sky")


def with_(base: BuiltinRenderer = FAST, **changes) -> BuiltinRenderer:
    return BuiltinRenderer(**{**base.__dict__, **changes})


def tilted_plane(slope: float, n: int = 201, spacing: float = 5.0) -> Heightfield:
    y = np.arange(n) * spacing
    return Heightfield(np.repeat((slope * y)[:, None], n, axis=1).astype(np.float32), spacing=spacing)


def black_share(hf, cam, settings) -> np.ndarray:
    """1 - styled/plain in green: how much of each pixel the (black) lines cover."""
    plain = render_heightfield(hf, cam, FAST)["rgb"][..., 1]
    got = render_heightfield(hf, cam, settings)["rgb"][..., 1]
    return 1.0 - got / plain


def test_contour_lines_on_a_tilted_plane_fall_on_the_analytic_rows():
    # z = 0.2·y; contours every 10 m lie on y = 50 k. Straight down from 400 m above (z at the centre 50)
    slope, step = 0.2, 10.0
    hf = tilted_plane(slope)
    cam = Camera((500.0, 500.0, 500.0), pitch=-90.0, fov=50.0, width=96, height=96)
    style = Style(contours=Contours(interval=step, index=5, width=1.5, index_width=2.0, colour=(0.0, 0.0, 0.0),
                                    opacity=1.0))
    c = black_share(hf, cam, with_(style=style))
    col = c[:, 48]
    found = 0
    for k in range(0, 21):
        z = k * step
        y = z / slope
        # the line's point (500, y, z) seen from the camera: the tangent of its angle from straight down
        # (toward +y, which is the image's up for heading 0), and the row at that tangent
        v = (y - 500.0) / (500.0 - z)
        row = (1.0 - v / math.tan(math.radians(25.0))) * 48 - 0.5
        if not 3 <= row <= 92:
            continue
        lo, hi = int(row) - 3, int(row) + 4
        w = col[lo:hi]
        centre = float((w * np.arange(lo, hi)).sum() / w.sum())
        assert centre == pytest.approx(row, abs=0.5), (k, centre, row)
        # screen width: width px, index contours (multiples of 50 m) index_width times as wide
        assert w.sum() == pytest.approx(1.5 * (2.0 if k % 5 == 0 else 1.0), rel=0.15), (k, w.sum())
        found += 1
    assert found >= 6


def test_contour_bands_step_the_tint_at_multiples_of_the_interval():
    slope, step = 0.2, 20.0
    hf = tilted_plane(slope)
    cam = Camera((500.0, 500.0, 500.0), pitch=-90.0, fov=50.0, width=96, height=96)
    hyps = Hypsometric(ramp="viridis", low=0.0, high=200.0)
    got = render_heightfield(hf, cam, with_(style=Style(hypsometric=hyps, contours=Contours(interval=step, opacity=0.0,
                                                                                            bands=True))))
    d = cam.ray_directions()
    z = cam.position[2] + got["depth"].astype(np.float64) * d[..., 2]
    g = got["rgb"][..., 1]
    band = np.floor(z / step)
    frac = z / step - band
    inner = (frac > 0.15) & (frac < 0.85)
    # within a band one colour (the plane is evenly lit), different colours in different bands
    for b in np.unique(band[inner]):
        vals = g[inner & (band == b)]
        assert vals.max() - vals.min() < 1e-4 * max(vals.max(), 1e-6) + 1e-6, b
    means = [g[inner & (band == b)].mean() for b in np.unique(band[inner])]
    assert len(means) >= 4 and np.all(np.diff(means) != 0)


def test_terraces_are_flat_with_steps_at_multiples_of_the_step():
    n = 129
    xs = (np.arange(n) - 64) * 10.0
    X, Y = np.meshgrid(xs, xs)
    cone = np.clip(300.0 - 0.5 * np.hypot(X, Y), 0.0, None)
    hf = Heightfield(cone.astype(np.float32), spacing=10.0, origin=(-640.0, -640.0))
    step = 40.0
    cam = Camera((0.0, -900.0, 900.0), heading=0.0, pitch=-45.0, fov=60.0, width=96, height=72)
    got = render_heightfield(hf, cam, with_(style=Style(terrace=step)))
    d = cam.ray_directions()
    hit = np.isfinite(got["depth"])
    z = np.where(hit, cam.position[2] + np.where(hit, got["depth"], 0.0).astype(np.float64) * d[..., 2], np.nan)
    on_step = np.abs(z - np.round(z / step) * step) < 1e-2
    flat = got["normal"][..., 2] > 1.0 - 1e-6
    # flat ground is at a multiple of the step, everywhere; and most of the cone is flat terraces
    assert np.all(on_step[hit & flat])
    assert flat[hit].mean() > 0.6
    np.testing.assert_array_equal(np.unique(np.round(z[hit & flat] / step)), np.arange(0, 8))
    np.testing.assert_array_equal(terraced(np.array([39.9, 40.0, 299.0]), step), [0.0, 40.0, 280.0])


def test_hypsometric_tint_is_the_ramp_at_each_hit_height():
    # the tint's colour over a white tint of the same brightness is the ramp's linear colour, per channel
    slope = 0.2
    hf = tilted_plane(slope)
    cam = Camera((500.0, 500.0, 500.0), pitch=-90.0, fov=50.0, width=64, height=64)
    lo, hi = 40.0, 160.0
    got = render_heightfield(hf, cam, with_(style=Style(hypsometric=Hypsometric(ramp="gist_earth", low=lo, high=hi))))
    # white everywhere: the ramp's low end (Greys starts at white), far above the plane's heights
    white = render_heightfield(hf, cam, with_(style=Style(hypsometric=Hypsometric(ramp="Greys", low=1e6, high=2e6))))
    d = cam.ray_directions()
    z = cam.position[2] + got["depth"].astype(np.float64) * d[..., 2]
    import matplotlib

    cmap = matplotlib.colormaps["gist_earth"]
    ratio = got["rgb"] / white["rgb"]
    # matplotlib's map is a table of 256 steps: the truth lies between its neighbouring entries
    f = (z - lo) / (hi - lo)
    near = np.stack([srgb_to_linear(np.asarray(cmap(f + k / 255))[..., :3]) for k in (-1, 0, 1)])
    assert np.all(ratio >= near.min(axis=0) * (1 - 1e-3) - 1e-4)
    assert np.all(ratio <= near.max(axis=0) * (1 + 1e-3) + 1e-4)
    assert np.ptp(f) > 0.5 and f.min() > 0.0  # the view spans most of the ramp


def test_legend_shows_the_ramp():
    img = legend_image(Hypsometric(ramp="bourke"), 0.0, 1000.0, contours=Contours(interval=200.0))
    h, w, c = img.shape
    assert c == 4 and (h, w) == (420, 160)
    # the bar's column: its bottom blue, its top red (Bourke's ramp)
    bar = img[:, int(w * 0.19), :3]
    inside = np.nonzero(bar.sum(axis=1) < 2.9)[0]
    top, bottom = bar[inside[2]], bar[inside[-3]]
    assert top[0] > 0.9 and top[2] < 0.1 and bottom[2] > 0.9 and bottom[0] < 0.1
    np.testing.assert_allclose(ramp_colours("bourke", 5), [[0, 0, 1], [0, 1, 1], [0, 1, 0], [1, 1, 0], [1, 0, 0]])


def test_earth_curvature_drops_the_ground_by_d2_over_2r():
    # level ground 60 km across seen from 200 m looking just below the horizon: with curvature each ray
    # meets the ground where h - t·sin(a) = -(t·cos(a))²/2R (d² measured from the camera's ground point)
    n = 601
    hf = Heightfield(np.zeros((n, n), np.float32), spacing=100.0, origin=(-30000.0, 0.0))
    cam = Camera((0.0, 0.0, 200.0), heading=0.0, pitch=-1.5, fov=6.0, width=32, height=48)
    flat = render_heightfield(hf, cam, FAST)
    curved = render_heightfield(hf, cam, with_(earth_curvature=True))
    d = cam.ray_directions()
    a = -np.arcsin(d[..., 2])  # depression of each ray
    hor = np.hypot(d[..., 0], d[..., 1])
    # 0 = 200 - t sin a + t² hor² / 2R
    A, B, C = hor**2 / (2 * EARTH_RADIUS), -np.sin(a), 200.0
    disc = B * B - 4 * A * C
    with np.errstate(invalid="ignore"):
        t_true = np.where(disc >= 0, (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A), np.inf)
    ground = cam.position[1] + t_true * d[..., 1]
    ok = np.isfinite(t_true) & (ground < 59000.0) & (t_true > 0) & (a > 0)
    assert ok.sum() > 200
    np.testing.assert_allclose(curved["depth"][ok], t_true[ok], rtol=2e-4)
    # and it matters: farther than on flat ground, by kilometres near the horizon
    both = ok & np.isfinite(flat["depth"]) & np.isfinite(curved["depth"])
    assert np.max((curved["depth"] - flat["depth"])[both]) > 1000.0
    # the sky starts lower: rays that would meet flat ground miss the curved Earth
    assert np.isinf(curved["depth"]).sum() > np.isinf(flat["depth"]).sum()


def test_mesh_wireframe_draws_the_lod_edges():
    hf = Heightfield(np.zeros((65, 65), np.float32), spacing=10.0)
    cam = Camera((320.0, 320.0, 300.0), pitch=-90.0, fov=60.0, width=128, height=128)
    mesh = MeshStyle(draw="wireframe", level=3, width=1.5, colour=(0.0, 0.0, 0.0), opacity=1.0)
    c = black_share(hf, cam, with_(style=Style(mesh=mesh)))
    # level 3 keeps every 8th row and column: edges along x = 80 k (and y), and the cells' diagonals
    half = 300.0 * math.tan(math.radians(30.0))
    row = 64
    for x in (240.0, 320.0, 400.0):
        col = ((x - 320.0) / half + 1) * 64 - 0.5
        j = int(round(col))
        assert c[row, j - 1:j + 2].max() > 0.5, x
    # the edges are thin lines: most of the ground is bare
    assert 0.02 < (c > 0.5).mean() < 0.3


def test_mesh_flat_triangles_shade_each_triangle_one_normal():
    n = 65
    xs = np.arange(n) * 10.0
    X, Y = np.meshgrid(xs, xs)
    bowl = ((X - 320.0) ** 2 + (Y - 320.0) ** 2) / 800.0
    hf = Heightfield(bowl.astype(np.float32), spacing=10.0)
    cam = Camera((320.0, 320.0, 900.0), pitch=-90.0, fov=50.0, width=96, height=96)
    smooth = render_heightfield(hf, cam, FAST)
    flat = render_heightfield(hf, cam, with_(style=Style(mesh=MeshStyle(draw="flat", level=3))))
    from terrain.mesh import lod_meshes

    faces = lod_meshes(hf, 4)[3].face_normals()
    faces = np.where(faces[:, 2:3] < 0, -faces, faces)
    nrm = flat["normal"].reshape(-1, 3)
    # the share of pixels whose normal is one of the level-3 faces' normals
    best = np.min(np.linalg.norm(nrm[:, None, :] - faces[None, :, :], axis=-1), axis=1)
    assert (best < 1e-3).mean() > 0.6
    assert len(np.unique(np.round(smooth["normal"].reshape(-1, 3), 3), axis=0)) > 5 * len(
        np.unique(np.round(nrm, 3), axis=0)) / 5  # smooth shading has many more normals


def test_orthophoto_colours_the_ground_where_its_georeference_says(tmp_path):
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_origin

    from terrain.geo import GeoRef

    georef = GeoRef("EPSG:32617", (600000.0, 4000000.0))
    hf = Heightfield(np.zeros((101, 101), np.float32), spacing=10.0, metadata={"georef": georef})
    # a lon/lat photo over the terrain: red west of the meridian through local x = 430 m, blue east of it
    to_ll = Transformer.from_crs("EPSG:32617", "EPSG:4326", always_xy=True)
    lon0, lat0 = to_ll.transform(599900.0, 4001100.0)
    lon1, lat1 = to_ll.transform(601100.0, 3999900.0)
    split_lon, _ = to_ll.transform(600430.0, 4000500.0)
    w, h = 600, 600
    res_x, res_y = (lon1 - lon0) / w, (lat0 - lat1) / h
    lons = lon0 + (np.arange(w) + 0.5) * res_x
    img = np.zeros((3, h, w), np.uint8)
    img[0, :, lons < split_lon] = 255
    img[2, :, lons >= split_lon] = 255
    path = tmp_path / "photo.tif"
    with rasterio.open(path, "w", driver="GTiff", width=w, height=h, count=3, dtype="uint8", crs="EPSG:4326",
                       transform=from_origin(lon0, lat0, res_x, res_y)) as dst:
        dst.write(img)
    settings = with_(orthophoto=str(path))
    assert settings.validate() == []
    cam = Camera((500.0, 500.0, 400.0), pitch=-90.0, fov=60.0, width=64, height=64)
    got = render_heightfield(hf, cam, settings)["rgb"]
    row = got[32]
    redness = row[:, 0] / (row[:, 0] + row[:, 2])
    edge = [k + (0.5 - redness[k]) / (redness[k + 1] - redness[k]) for k in range(63)
            if (redness[k] - 0.5) * (redness[k + 1] - 0.5) < 0]
    # the meridian is not quite a grid line in UTM: its local x at this row's y
    lat_row = to_ll.transform(600500.0, 4000500.0)[1]
    x_split = Transformer.from_crs("EPSG:4326", "EPSG:32617", always_xy=True).transform(split_lon, lat_row)[0] - 600000.0
    half = 400.0 * math.tan(math.radians(30.0))
    want = ((x_split - 500.0) / half + 1) * 32 - 0.5
    assert len(edge) == 1 and edge[0] == pytest.approx(want, abs=0.6)
    assert redness[5] > 0.99 and redness[60] < 0.01


# ---------------------------------------------------------------- every style in a real job (farm run)

JOB = """\
name: styled
output: out
frames: 0-1
terrain:
  fbm: {{seed: 3, size: 65, cell: 30, height: 600}}
camera:
  keyframes:
    - {{frame: 0, position: [960, -400, 1400], heading: 0, pitch: -40, fov: 70}}
    - {{frame: 1, position: [1000, -380, 1380], heading: 3, pitch: -40, fov: 70}}
view:
  mono: {{width: 64, height: 48}}
render:
  engine: builtin
  format: png
{render}
cluster:
  local: {{workers: 1, threads: 1}}
"""


def _write_gpkg(tmp) -> str:
    """A GeoPackage in EPSG:3857 whose coordinates are the (unreferenced) terrain's local metres."""
    import os

    import pyogrio.raw
    import shapely

    geoms = [shapely.LineString([(0, 900), (1920, 1000)]), shapely.Polygon([(600, 600), (1000, 600), (1000, 900)]),
             shapely.Point(1300, 1200)]
    path = str(tmp / "features.gpkg")
    for name, geom, layer in (("road", geoms[0], "roads"), ("lake", geoms[1], "lakes"), ("Summit", geoms[2], "peaks")):
        pyogrio.raw.write(path, np.array([shapely.to_wkb(geom)], dtype=object), [np.array([name], dtype=object)],
                          fields=["name"], layer=layer, driver="GPKG", crs="EPSG:3857",
                          geometry_type={"roads": "LineString", "lakes": "Polygon", "peaks": "Point"}[layer],
                          append=os.path.exists(path))
    return path


def _orthophoto(tmp) -> str:
    import rasterio
    from rasterio.transform import from_origin

    path = str(tmp / "photo.tif")
    img = np.zeros((3, 64, 64), np.uint8)
    img[0] = np.linspace(0, 255, 64, dtype=np.uint8)[None, :]
    img[1] = 128
    with rasterio.open(path, "w", driver="GTiff", width=64, height=64, count=3, dtype="uint8", crs="EPSG:3857",
                       transform=from_origin(0.0, 1920.0, 30.0, 30.0)) as dst:
        dst.write(img)
    return path


STYLED_JOBS = {
    "tint-contours-terrace-curvature": lambda tmp: {
        "style": {"hypsometric": {"ramp": "gist_earth", "legend": True}, "contours": {"interval": 50, "bands": True},
                  "terrace": 25.0}, "earth_curvature": True},
    "overlays-wireframe": lambda tmp: {
        "overlays": [{"path": _write_gpkg(tmp), "style": {"colour": [1, 0.8, 0], "width": 3, "units": "px",
                                                           "label": "name"}}],
        "style": {"mesh": {"draw": "wireframe", "level": 3}}},
    "orthophoto-flat-mesh": lambda tmp: {"orthophoto": _orthophoto(tmp), "style": {"mesh": {"draw": "flat", "level": 2}}},
}


@pytest.mark.parametrize("name", list(STYLED_JOBS))
def test_every_style_runs_in_a_real_job(tmp_path, name):
    import yaml
    from click.testing import CliRunner

    from farm.cli import cli
    from projections.imageio import read_image

    render = yaml.safe_dump(STYLED_JOBS[name](tmp_path), default_flow_style=False, sort_keys=False)
    (tmp_path / "job.yaml").write_text(JOB.format(render="\n".join("  " + line for line in render.splitlines())))
    res = CliRunner().invoke(cli, ["run", str(tmp_path / "job.yaml"), "--no-progress"])
    assert res.exit_code == 0, res.output
    frames = [read_image(str(tmp_path / "out" / f"styled.{f:04d}.png")).pixels for f in (0, 1)]
    for px in frames:
        assert px.shape[:2] == (48, 64) and np.isfinite(px).all() and px.std() > 0.01
    if name.startswith("tint"):
        legend = read_image(str(tmp_path / "out" / "legend.png")).pixels
        assert legend.shape[2] == 4 and legend[..., :3].std() > 0.05


def test_a_bad_style_stops_farm_run_with_its_yaml_path(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    text = JOB.format(render="  style:\n    contours: {interval: -5}\n    hypsometric: {ramp: terrian}")
    (tmp_path / "job.yaml").write_text(text)
    res = CliRunner().invoke(cli, ["run", str(tmp_path / "job.yaml"), "--no-progress"])
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert "render.style.contours.interval: expected a positive number of metres, got -5.0" in res.output
    assert "render.style.hypsometric.ramp" in res.output and "did you mean 'terrain'" in res.output, res.output
    assert not (tmp_path / "out").exists()


@pytest.mark.filterwarnings("ignore::UserWarning")  # rasterio's NotGeoreferencedWarning: the point of the test
def test_an_orthophoto_without_a_crs_fails_the_render_naming_it(tmp_path):
    import rasterio

    from farm.renderers.errors import RenderError

    path = tmp_path / "photo.tif"
    with rasterio.open(path, "w", driver="GTiff", width=8, height=8, count=3, dtype="uint8") as dst:
        dst.write(np.zeros((3, 8, 8), np.uint8))
    hf = Heightfield(np.zeros((9, 9), np.float32), spacing=10.0)
    cam = Camera((40.0, 40.0, 100.0), pitch=-90.0, fov=60.0, width=8, height=8)
    with pytest.raises(RenderError) as info:
        render_heightfield(hf, cam, with_(orthophoto=str(path)))
    assert info.value.path == str(path) and "no CRS" in str(info.value) and not info.value.retryable


def test_the_legend_is_written_again_when_the_ramp_changes(tmp_path):
    from farm.renderers.builtin.renderer import write_legend
    from projections.imageio import read_image

    hf = tilted_plane(0.2, n=21)
    path = str(tmp_path / "legend.png")
    write_legend(path, with_(style=Style(hypsometric=Hypsometric(ramp="bourke"))), hf)
    first = read_image(path).pixels
    mtime = os.path.getmtime(path)
    write_legend(path, with_(style=Style(hypsometric=Hypsometric(ramp="bourke"))), hf)  # same: left alone
    assert os.path.getmtime(path) == mtime
    write_legend(path, with_(style=Style(hypsometric=Hypsometric(ramp="viridis"))), hf)
    assert not np.array_equal(read_image(path).pixels, first)
