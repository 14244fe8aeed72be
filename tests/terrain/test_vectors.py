"""Vector features: real GeoJSON/GeoPackage/Shapefile/GPX files written here, read onto a terrain and
checked against pyproj run independently; styles, segments and polygon fills against hand-computed areas."""
from __future__ import annotations

import contextlib
import json
import pickle

import numpy as np
import pyogrio.raw
import pytest
import shapely
from pyproj import Transformer

from terrain.errors import FeatureFileError, TerrainError
from terrain.geo.features import FeatureStyle, Overlay, SegmentSet, point_labels, polygon_mask, segments, srgb_to_linear
from terrain.geo.vectors import Features, Line, Polygon, read_features

try:
    from terrain.geo import GeoRef
except ImportError:  # pragma: no cover - H1's module; the reader needs only its two fields
    from types import SimpleNamespace as GeoRef  # type: ignore

UTM17 = "EPSG:32617"
OFFSET = (740000.0, 4040000.0)  # local (0, 0) in UTM 17N, near 36.5°N 84.3°W
GEO = GeoRef(crs=UTM17, offset=OFFSET)


def expected_local(lon, lat, src="EPSG:4326"):
    """Independent truth: pyproj's own transform to UTM 17N, less the offset."""
    e, n = Transformer.from_crs(src, UTM17, always_xy=True).transform(np.asarray(lon, float), np.asarray(lat, float))
    return np.column_stack([np.asarray(e) - OFFSET[0], np.asarray(n) - OFFSET[1]])


def write_geojson(path, features):
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": props, "geometry": geom} for geom, props in features]}))
    return path


def write_layer(path, geoms, props: dict, crs, driver, geometry_type, layer=None):
    fields = list(props)
    pyogrio.raw.write(str(path), np.array(shapely.to_wkb(geoms), dtype=object),
                      [np.asarray(props[f]) for f in fields], fields, crs=crs, driver=driver,
                      geometry_type=geometry_type, layer=layer)
    return path


ROAD = [[-84.30, 36.50], [-84.28, 36.51], [-84.25, 36.505]]
LAKE = [[-84.29, 36.52], [-84.27, 36.52], [-84.27, 36.54], [-84.29, 36.54], [-84.29, 36.52]]
ISLAND = [[-84.285, 36.525], [-84.28, 36.525], [-84.28, 36.53], [-84.285, 36.525]]


def test_geojson_in_lonlat_lands_where_pyproj_puts_it(tmp_path):
    path = write_geojson(tmp_path / "f.geojson", [
        ({"type": "LineString", "coordinates": ROAD}, {"kind": "road", "lanes": 2}),
        ({"type": "Polygon", "coordinates": [LAKE, ISLAND]}, {"kind": "lake"}),
        ({"type": "MultiLineString", "coordinates": [ROAD[:2], ROAD[1:]]}, {"kind": "river"}),
        ({"type": "MultiPoint", "coordinates": [[-84.3, 36.5], [-84.2, 36.6]]}, {"name": "twin peaks"}),
    ])
    f = read_features(path, GEO)
    assert (len(f.lines), len(f.polygons), len(f.points)) == (3, 1, 2)  # multi-geometries split
    np.testing.assert_allclose(f.lines[0].xy, expected_local(*np.array(ROAD).T), atol=1e-6)
    assert f.lines[0].properties == {"kind": "road", "lanes": 2}
    assert [l.properties["kind"] for l in f.lines[1:]] == ["river", "river"]
    np.testing.assert_allclose(f.lines[2].xy, expected_local(*np.array(ROAD[1:]).T), atol=1e-6)
    lake = f.polygons[0]
    assert len(lake.xy) == 2 and lake.properties == {"kind": "lake"}
    np.testing.assert_allclose(lake.exterior, expected_local(*np.array(LAKE).T), atol=1e-6)
    np.testing.assert_allclose(lake.holes[0], expected_local(*np.array(ISLAND).T), atol=1e-6)
    np.testing.assert_allclose(f.points[1].xy, expected_local([-84.2], [36.6]), atol=1e-6)
    assert f.points[0].xy.shape == (1, 2) and f.points[0].properties["name"] == "twin peaks"
    # a sanity figure not from pyproj: 0.02° of latitude is about 2.22 km on the ground
    assert np.hypot(*(lake.exterior[2] - lake.exterior[1])) == pytest.approx(2220, rel=0.01)


def test_geopackage_in_utm_and_in_the_next_zone(tmp_path):
    pts = np.array([[741000.0, 4041000.0], [742500.0, 4040500.0], [745000.0, 4043000.0]])
    same = write_layer(tmp_path / "same.gpkg", [shapely.LineString(pts)], {"name": np.array(["trail"], object)},
                       UTM17, "GPKG", "LineString")
    f = read_features(same, GEO)
    np.testing.assert_allclose(f.lines[0].xy, pts - OFFSET, atol=1e-6)  # the same CRS: only the offset
    # the same place in UTM 16N (the zone west of it): reprojected to 17N
    e16, n16 = Transformer.from_crs(UTM17, "EPSG:32616", always_xy=True).transform(pts[:, 0], pts[:, 1])
    zone16 = write_layer(tmp_path / "z16.gpkg", [shapely.LineString(np.column_stack([e16, n16]))],
                         {"name": np.array(["trail"], object)}, "EPSG:32616", "GPKG", "LineString")
    g = read_features(zone16, GEO)
    np.testing.assert_allclose(g.lines[0].xy, pts - OFFSET, atol=1e-3)
    assert g.lines[0].properties == {"name": "trail"}


def test_geopackage_layers_all_by_default_or_the_one_named(tmp_path):
    path = tmp_path / "two.gpkg"
    write_layer(path, [shapely.Point(741000.0, 4041000.0)], {"name": np.array(["a"], object)}, UTM17, "GPKG",
                "Point", layer="peaks")
    pyogrio.raw.write(str(path), np.array(shapely.to_wkb([shapely.LineString([(740000, 4040000), (740100, 4040000)])]),
                                          dtype=object), [], [], crs=UTM17, driver="GPKG", geometry_type="LineString",
                      layer="roads", append=True)
    both = read_features(path, GEO)
    assert (len(both.points), len(both.lines)) == (1, 1)
    only = read_features(path, GEO, layer="roads")
    assert (len(only.points), len(only.lines)) == (0, 1)
    np.testing.assert_allclose(only.lines[0].xy, [[0, 0], [100, 0]])
    with pytest.raises(FeatureFileError, match=r"no layer 'rivers'.*peaks.*roads|no layer 'rivers'.*roads.*peaks"):
        read_features(path, GEO, layer="rivers")


def test_shapefile_with_prj_in_web_mercator_and_without_prj(tmp_path):
    lonlat = np.array(ROAD)
    x, y = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True).transform(lonlat[:, 0], lonlat[:, 1])
    shp = write_layer(tmp_path / "roads.shp", [shapely.LineString(np.column_stack([x, y]))],
                      {"kind": np.array(["road"], object)}, "EPSG:3857", "ESRI Shapefile", "LineString")
    f = read_features(shp, GEO)
    np.testing.assert_allclose(f.lines[0].xy, expected_local(lonlat[:, 0], lonlat[:, 1]), atol=1e-3)
    assert set(Overlay(path=str(shp)).inputs()) >= {str(shp), str(tmp_path / "roads.prj"), str(tmp_path / "roads.dbf")}
    (tmp_path / "roads.prj").unlink()
    with pytest.raises(FeatureFileError, match=r"roads\.shp: the Shapefile file has no CRS \(a \.shp needs its \.prj"):
        read_features(shp, GEO)
    (tmp_path / "roads.prj").write_text("this is not a CRS")  # GDAL passes over it: no CRS at all
    with pytest.raises(FeatureFileError, match=r"roads\.shp: its \.prj names an unknown CRS 'this is not a CRS'"):
        read_features(shp, GEO)
    (tmp_path / "roads.prj").write_text('LOCAL_CS["arbitrary",UNIT["metre",1]]')
    with pytest.raises(FeatureFileError, match=r"roads\.shp: the CRS 'arbitrary' is not tied to the Earth"):
        read_features(shp, GEO)


GPX = """<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="tgs-farm tests" xmlns="http://www.topografix.com/GPX/1/1">
  <wpt lat="36.55" lon="-84.26"><ele>510</ele><name>summit</name></wpt>
  <trk><name>morning walk</name><trkseg>
    <trkpt lat="36.50" lon="-84.30"><ele>300</ele></trkpt>
    <trkpt lat="36.51" lon="-84.29"><ele>320</ele></trkpt>
    <trkpt lat="36.52" lon="-84.27"><ele>350</ele></trkpt>
  </trkseg></trk>
</gpx>
"""


def test_gpx_track_and_waypoint(tmp_path):
    path = tmp_path / "walk.gpx"
    path.write_text(GPX)
    f = read_features(path, GEO, layer="tracks")
    assert len(f.lines) == 1 and not f.points and f.lines[0].properties["name"] == "morning walk"
    np.testing.assert_allclose(f.lines[0].xy, expected_local([-84.30, -84.29, -84.27], [36.50, 36.51, 36.52]), atol=1e-6)
    w = read_features(path, GEO, layer="waypoints")
    assert [p.properties["name"] for p in w.points] == ["summit"]
    np.testing.assert_allclose(w.points[0].xy, expected_local([-84.26], [36.55]), atol=1e-6)
    everything = read_features(path, GEO)  # waypoints, routes and tracks; not the track's vertices again
    assert len(everything.lines) == 1 and len(everything.points) == 1
    assert len(read_features(path, GEO, layer="track_points").points) == 3
    labels = point_labels(w, FeatureStyle(label="name"))
    assert [(l.text, round(l.x, 6)) for l in labels] == [("summit", round(float(w.points[0].xy[0, 0]), 6))]


def test_the_shipped_jacksboro_features_lie_on_the_jacksboro_dem():
    from pathlib import Path

    import rasterio

    root = Path(__file__).resolve().parents[2] / "examples" / "data"
    f = read_features(root / "jacksboro_features.geojson", GEO)
    assert {l.properties["kind"] for l in f.lines} == {"river", "road"}
    with rasterio.open(root / "jacksboro.tif") as ds:
        w, s, e, n = ds.bounds
    box = expected_local([w, e, e, w], [s, s, n, n])
    x0, x1, y0, y1 = box[:, 0].min(), box[:, 0].max(), box[:, 1].min(), box[:, 1].max()
    for line in f.lines:
        assert ((line.xy[:, 0] >= x0) & (line.xy[:, 0] <= x1) & (line.xy[:, 1] >= y0) & (line.xy[:, 1] <= y1)).all()


# --- bad input ------------------------------------------------------------------------------------

@pytest.mark.filterwarnings("ignore:File .* has GPKG application_id, but non conformant file extension")
def test_a_file_that_is_not_what_its_extension_says(tmp_path):
    fake = tmp_path / "roads.geojson"
    fake.write_bytes(b"PK\x03\x04 not geojson at all")
    with pytest.raises(FeatureFileError, match=r"roads\.geojson: not a GeoJSON file"):
        read_features(fake, GEO)
    # a real GeoPackage named .geojson is not silently read as one
    gpkg = write_layer(tmp_path / "real.gpkg", [shapely.Point(740000, 4040000)], {}, UTM17, "GPKG", "Point")
    renamed = tmp_path / "renamed.geojson"
    renamed.write_bytes(gpkg.read_bytes())
    with pytest.raises(FeatureFileError, match=r"renamed\.geojson: not a GeoJSON file: it reads as GPKG"):
        read_features(renamed, GEO)
    gpx = tmp_path / "track.gpx"
    gpx.write_text('{"type": "FeatureCollection", "features": []}')
    with pytest.raises(FeatureFileError, match=r"track\.gpx: not a GPX file"):
        read_features(gpx, GEO)
    with pytest.raises(FeatureFileError, match=r"roads\.kml: unknown feature file extension '\.kml'"):
        read_features(tmp_path / "roads.kml", GEO)
    with pytest.raises(FeatureFileError, match="no such file"):
        read_features(tmp_path / "absent.gpkg", GEO)


def test_an_unknown_crs_and_coordinates_that_do_not_project(tmp_path):
    bogus = tmp_path / "bogus.geojson"
    bogus.write_text(json.dumps({"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "EPSG:999999"}},
                                 "features": [{"type": "Feature", "properties": {},
                                               "geometry": {"type": "Point", "coordinates": [1, 2]}}]}))
    # GDAL falls back to WGS 84 for a crs member it cannot parse; the reader refuses it instead
    with pytest.raises(FeatureFileError, match=r"bogus\.geojson: its crs member names an unknown CRS 'EPSG:999999'"):
        read_features(bogus, GEO)
    # a crs member pyproj knows is honoured (GeoJSON 2008): UTM 17N coordinates land as they are
    named = tmp_path / "named.geojson"
    named.write_text(json.dumps({"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "EPSG:32617"}},
                                 "features": [{"type": "Feature", "properties": {},
                                               "geometry": {"type": "Point", "coordinates": [741000.0, 4041000.0]}}]}))
    np.testing.assert_allclose(read_features(named, GEO).points[0].xy, [[1000.0, 1000.0]], atol=1e-6)
    off = write_geojson(tmp_path / "off.geojson", [({"type": "Point", "coordinates": [-84.0, 123.0]}, {})])
    with pytest.raises(FeatureFileError, match=r"off\.geojson: .*feature 0 .*do not project"):
        read_features(off, GEO)


def test_empty_and_degenerate_geometries_name_the_feature(tmp_path):
    empty = write_geojson(tmp_path / "empty.geojson", [({"type": "LineString", "coordinates": ROAD}, {}),
                                                        (None, {"name": "nowhere"})])
    with pytest.raises(FeatureFileError, match=r"empty\.geojson: layer '\w+' feature 1 has an empty geometry"):
        read_features(empty, GEO)
    one = write_geojson(tmp_path / "one.geojson", [({"type": "Point", "coordinates": [-84.3, 36.5]}, {}),
                                                    ({"type": "LineString", "coordinates": [[-84.3, 36.5]]}, {})])
    with pytest.raises(FeatureFileError, match=r"one\.geojson: layer 'one' feature 1 has an invalid geometry .*at least two"):
        read_features(one, GEO)
    err = pickle.loads(pickle.dumps(FeatureFileError("a.gpkg", "m")))
    assert (type(err), err.path, err.message, err.retryable) == (FeatureFileError, "a.gpkg", "m", False)
    assert isinstance(err, TerrainError)


# --- styles, segments, fills -------------------------------------------------------------------

def test_style_by_property_and_its_problems():
    s = FeatureStyle(colour=(0.5, 0.5, 0.5), by="kind", colours={"river": [0.0, 0.0, 1.0], 3: [1.0, 0.0, 0.0]},
                     width=3.0, units="px", opacity=0.5)
    assert s.validate() == []
    assert hash(Overlay(path="a.gpkg", style=s)) == hash(Overlay(path="a.gpkg", style=s))  # settings may be cache keys
    assert s.colour_of({"kind": "river"}) == (0.0, 0.0, 1.0)
    assert s.colour_of({"kind": "3"}) == (1.0, 0.0, 0.0) and s.colour_of({"kind": 3}) == (1.0, 0.0, 0.0)
    assert s.colour_of({"kind": "road"}) == (0.5, 0.5, 0.5) and s.colour_of({}) == (0.5, 0.5, 0.5)
    np.testing.assert_allclose(s.rgba_of({}), [0.21404114, 0.21404114, 0.21404114, 0.5], rtol=1e-6)  # sRGB 0.5
    assert float(srgb_to_linear(0.04045)) == pytest.approx(0.04045 / 12.92)
    bad = FeatureStyle(colour=(2.0, 0, 0), width=0.0, units="pt", opacity=1.5, colours={"x": [1, 1]})
    assert {name for name, _ in bad.validate()} == {"colour", "width", "units", "opacity", "colours"}
    assert ("style.width", "must be a positive number, got 0.0") in Overlay(path="x.geojson", style=bad).validate()
    assert Overlay(path="x.dxf").validate()[0][1].startswith("x.dxf: expected a feature file")
    with pytest.raises(TerrainError, match="style.colour"):
        segments(Features(), bad)


def test_segments_carry_each_piece_with_its_style():
    f = Features(lines=(Line(np.array([[0.0, 0], [3, 4], [3, 4], [6, 8]]), {"kind": "river"}),
                        Line(np.array([[10.0, 0], [10, 1]]), {"kind": "road"})),
                 polygons=(Polygon((np.array([[0.0, 0], [1, 0], [1, 1], [0, 0]]),), {"kind": "lake"}),))
    style = FeatureStyle(by="kind", colours={"river": [0.0, 0.0, 1.0]}, colour=(1.0, 0.0, 0.0), width=5.0, units="m")
    s = segments(f, style)
    assert len(s) == 3  # the repeated vertex gives no zero-length piece; the polygon is a fill, not lines
    np.testing.assert_array_equal(s.xy0, [[0, 0], [3, 4], [10, 0]])
    np.testing.assert_array_equal(s.xy1, [[3, 4], [6, 8], [10, 1]])
    np.testing.assert_array_equal(s.rgba, [[0, 0, 1, 1], [0, 0, 1, 1], [1, 0, 0, 1]])
    assert s.rgba.dtype == np.float32 and s.width.dtype == np.float32 and not s.pixels.any()
    outlined = segments(f, FeatureStyle(outline=True, units="px"))
    assert len(outlined) == 6 and outlined.pixels.all()
    both = SegmentSet.concat([s, SegmentSet.empty(), outlined])
    assert len(both) == 9 and both.pixels.tolist() == [False] * 3 + [True] * 6


def test_polygon_mask_covers_the_exact_area_and_keeps_the_hole():
    # a 7 × 5 m rectangle from (1.3, 2.2) with a 2 × 2 m hole, on a 1 m grid whose texels are centred on the points
    outer = np.array([[1.3, 2.2], [8.3, 2.2], [8.3, 7.2], [1.3, 7.2], [1.3, 2.2]])
    hole = np.array([[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0], [4.0, 4.0]])
    f = Features(polygons=(Polygon((outer, hole), {}),))
    style = FeatureStyle(colour=(1.0, 1.0, 1.0), opacity=1.0)
    m = polygon_mask(f, style, shape=(12, 12), spacing=1.0, origin=(0.0, 0.0))
    assert m.shape == (12, 12, 4) and m.dtype == np.float32
    a = m[..., 3]
    assert a.sum() == pytest.approx(7 * 5 - 4, rel=0.005)  # area in texels of 1 m² (Agg rounds edges up ≤ 1/255)
    assert a[3, 3] == pytest.approx(1.0) and a[5, 5] == 0.0 and a[0, 0] == 0.0  # inside, in the hole, outside
    # texel (row 2, col 5) spans y 1.5..2.5: the edge y = 2.2 leaves 0.3 of it covered; col 1 spans x 0.5..1.5: 0.2
    assert a[2, 5] == pytest.approx(0.3, abs=1 / 255) and a[4, 1] == pytest.approx(0.2, abs=1 / 255)
    assert a[2, 1] == pytest.approx(0.3 * 0.2, abs=1 / 255)
    # the hole's edge x = 4.0 halves texel column 4 (x 3.5..4.5)
    assert a[5, 4] == pytest.approx(0.5, abs=1 / 255)
    np.testing.assert_allclose(m[..., :3], a[..., None] * np.ones(3), atol=1e-6)  # premultiplied white
    # rings given the other way round (exterior clockwise) fill the same
    rev = Features(polygons=(Polygon((outer[::-1], hole[::-1]), {}),))
    np.testing.assert_allclose(polygon_mask(rev, style, (12, 12), 1.0), m)
    fine = polygon_mask(f, style, (12, 12), 1.0, supersample=4)[..., 3]
    assert fine.sum() == pytest.approx(31, rel=0.005) and abs(fine - a).max() < 0.02
    # a shifted origin moves the fill with it; half opacity halves alpha
    half = polygon_mask(f, FeatureStyle(opacity=0.5), (12, 12), 1.0, origin=(-1.0, 0.0))[..., 3]
    np.testing.assert_allclose(half[:, 1:], 0.5 * a[:, :-1], atol=1 / 255)


def test_polygon_mask_composites_colours_over_each_other():
    a = np.array([[0.0, 0], [4, 0], [4, 4], [0, 4], [0, 0]])
    b = a + 2.0
    f = Features(polygons=(Polygon((a,), {"k": "a"}), Polygon((b,), {"k": "b"})))
    style = FeatureStyle(by="k", colours={"a": [1.0, 0.0, 0.0], "b": [0.0, 0.0, 1.0]}, opacity=0.5)
    m = polygon_mask(f, style, (8, 8), 1.0, origin=(0.5, 0.5))  # texels span whole metres
    assert m[1, 1].tolist() == pytest.approx([0.5, 0, 0, 0.5], abs=1 / 255)
    assert m[5, 5].tolist() == pytest.approx([0, 0, 0.5, 0.5], abs=1 / 255)
    assert m[3, 3].tolist() == pytest.approx([0.25, 0, 0.5, 0.75], abs=1 / 255)  # b over a


def test_the_features_doc_example_runs(tmp_path):
    """docs/terrain-features.md's worked example, run as written in a folder holding examples/data."""
    import re
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "terrain-features.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    shutil.copytree(root / "examples" / "data", tmp_path / "examples" / "data")
    out = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    shown = re.search(r"^# (.*)$", block, re.M).group(1)
    printed = out.stdout.strip()
    n_lines, n_segs, rest = printed.split(" ", 2)
    assert shown.split(" ", 2)[0] == n_lines and int(n_segs) > 50 and rest == shown.split(" ", 2)[2]
    assert (tmp_path / "jacksboro.svg").stat().st_size > 0 and "(engraving:" in (tmp_path / "jacksboro.nc").read_text()


def test_the_features_doc_module_table_names_exist():
    import importlib
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "terrain-features.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `(terrain[\w.]*)` \| (.*) \|$", text, re.M)
    assert len(rows) == 4
    for module, names in rows:
        mod = importlib.import_module(module)
        for name in re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", names)):
            assert hasattr(mod, name), f"{module}.{name}"


def test_an_overlay_from_yaml_resolves_its_path_and_reports_bad_style_keys(tmp_path):
    from jobs.schema import Builder
    from jobs.yamlsource import load_located

    write_geojson(tmp_path / "roads.geojson", [({"type": "LineString", "coordinates": ROAD}, {"kind": "road"})])
    spec = tmp_path / "job.yaml"
    spec.write_text("overlay: {path: roads.geojson, layer: roads,\n"
                    "          style: {colour: [1, 0.5, 0], width: 3, units: m, by: kind, colours: {road: [1, 1, 0]}}}\n"
                    "bad: {path: roads.geojson, style: {width: -2, units: pt, colour: [1, 1]}}\n")
    doc = load_located(spec.read_text(), str(spec))
    b = Builder(doc, str(tmp_path))
    ov = b.build(Overlay, doc.data["overlay"], "overlay")
    assert not b.problems and ov.path == str(tmp_path / "roads.geojson") and ov.validate() == []
    assert ov.style.colour == (1.0, 0.5, 0.0) and ov.style.colour_of({"kind": "road"}) == (1, 1, 0)
    f = ov.read(GEO)
    assert segments(f, ov.style).pixels.tolist() == [False, False]
    with contextlib.suppress(Exception):  # the builder stops at the first bad mapping once it has noted it
        b.build(Overlay, doc.data["bad"], "bad")
    text = "\n".join(str(p) for p in b.problems)
    assert "bad.style.units" in text and "bad.style.colour" in text and "bad.style.width" in text, text


def test_polygons_of_one_colour_fill_their_union():
    ring = np.array([[0.0, 0], [6, 0], [6, 6], [0, 6], [0, 0]])
    hole = np.array([[2.0, 2], [4, 2], [4, 4], [2, 4], [2, 2]])
    patch = np.array([[2.5, 2.5], [3.5, 2.5], [3.5, 3.5], [2.5, 3.5], [2.5, 2.5]]) + np.array([0.0, 0.0])
    f = Features(polygons=(Polygon((ring, hole), {}), Polygon((ring + 1.0,), {}), Polygon((patch,), {})))
    a = polygon_mask(f, FeatureStyle(opacity=0.5), (10, 10), 1.0, origin=(0.5, 0.5))[..., 3]
    # texels span whole metres: (row j, col i) covers x i..i+1, y j..j+1
    assert a[0, 0] == pytest.approx(0.5, abs=1 / 255)  # one polygon, half opacity
    assert a[3, 3] == pytest.approx(0.5, abs=1 / 255)  # in the first one's hole, covered by the second
    assert a[2, 2] == pytest.approx(0.5, abs=1 / 255)  # the hole of one, inside the shifted ring: once, not twice
    assert a.sum() == pytest.approx(0.5 * (36 + 36 - 25), rel=0.01)  # the union's area, each texel once


@pytest.mark.filterwarnings("ignore:File .* has GPKG application_id, but non conformant file extension")
def test_overlay_validation_reads_the_headers_as_the_reader_checks_them(tmp_path):
    good = write_geojson(tmp_path / "good.geojson", [({"type": "LineString", "coordinates": ROAD}, {})])
    assert Overlay(path=str(good)).validate() == []
    gpkg = write_layer(tmp_path / "real.gpkg", [shapely.Point(740000, 4040000)], {}, UTM17, "GPKG", "Point",
                       layer="peaks")
    renamed = tmp_path / "renamed.geojson"
    renamed.write_bytes(gpkg.read_bytes())
    (field, message), = Overlay(path=str(renamed)).validate()
    assert field == "path" and "renamed.geojson: not a GeoJSON file: it reads as GPKG" in message
    (field, message), = Overlay(path=str(gpkg), layer="roads").validate()
    assert field == "layer" and "no layer 'roads'; the file's layers: peaks" in message
    shp = write_layer(tmp_path / "r.shp", [shapely.LineString([(0, 0), (1, 1)])], {}, UTM17, "ESRI Shapefile",
                      "LineString")
    (tmp_path / "r.prj").unlink()
    (field, message), = Overlay(path=str(shp)).validate()
    assert field == "path" and "r.shp: the Shapefile file has no CRS" in message


def test_a_shapefile_whose_prj_gdal_cannot_parse_is_a_feature_file_error(tmp_path):
    from terrain.geo.vectors import check_feature_file

    shp = write_layer(tmp_path / "roads.shp", [shapely.LineString([(0, 0), (1, 1)])], {}, "EPSG:4326",
                      "ESRI Shapefile", "LineString")
    for prj in ("GEOGCS[", 'PROJCS["UTM",GEOGCS["WGS 84"],PROJECTION["Transverse_Mercator"]]'):  # truncated, no datum
        (tmp_path / "roads.prj").write_text(prj)
        for call in (lambda: read_features(shp, GEO), lambda: check_feature_file(shp)):
            with pytest.raises(FeatureFileError, match=r"roads\.shp: its \.prj names a CRS GDAL cannot read"):
                call()
        (field, message), = Overlay(path=str(shp)).validate()
        assert field == "path" and "its .prj names a CRS GDAL cannot read" in message


#: the terrain of examples/data/jacksboro.tif (UTM 16N), which the road and the lake lie on
JACKSBORO = GeoRef("EPSG:32616", (731900.6, 4037501.2))
JACKSBORO_EXTENT = (0.0, 0.0, 28944.8, 30809.8)


def _swapped(coords):
    return [c[::-1] for c in coords]


def test_features_off_the_terrain_are_named_with_both_extents_and_swapped_axes_suggested(tmp_path):
    from terrain.geo.vectors import off_terrain

    extent = JACKSBORO_EXTENT
    ok = read_features(write_geojson(tmp_path / "ok.geojson", [({"type": "LineString", "coordinates": ROAD}, {})]), JACKSBORO)
    assert _touches_on(ok, extent) and off_terrain(ok, extent, JACKSBORO) is None
    swapped = read_features(write_geojson(tmp_path / "swapped.geojson", [
        ({"type": "LineString", "coordinates": _swapped(ROAD)}, {})]), JACKSBORO)
    message = off_terrain(swapped, extent, JACKSBORO)
    assert message.startswith(f"{tmp_path / 'swapped.geojson'}: none of its features lies on the terrain")
    assert "the terrain x 0..28945 m, y 0..30810 m (longitude -84.4123..-84.0792" in message
    assert "longitude 36.5000..36.5100, latitude -84.3000..-84.2500" in message  # where the file's numbers put them
    assert "with longitude and latitude swapped they would lie on it" in message
    elsewhere = read_features(write_geojson(tmp_path / "far.geojson", [  # in Australia: no swap puts it on the terrain
        ({"type": "LineString", "coordinates": [[-84.3, 30.0], [-84.2, 30.1]]}, {})]), JACKSBORO)
    message = off_terrain(elsewhere, extent, JACKSBORO)
    assert "none of its features lies on the terrain" in message and "swapped" not in message
    # one feature of several on the terrain is enough
    both = read_features(write_geojson(tmp_path / "both.geojson", [
        ({"type": "LineString", "coordinates": [[-84.3, 30.0], [-84.2, 30.1]]}, {}),
        ({"type": "Point", "coordinates": ROAD[0]}, {})]), JACKSBORO)
    assert off_terrain(both, extent, JACKSBORO) is None


def _touches_on(features, extent):
    xy = features.lines[0].xy
    return (xy[:, 0] >= extent[0]).all() and (xy[:, 0] <= extent[2]).all() and (xy[:, 1] >= extent[1]).all()


def test_a_render_of_an_overlay_off_the_terrain_fails_without_retry(tmp_path):
    from farm.renderers.builtin.drawings import drawings_for
    from farm.renderers.builtin.settings import BuiltinRenderer
    from farm.renderers.errors import RenderError
    from terrain import Heightfield

    path = write_geojson(tmp_path / "roads.geojson", [({"type": "LineString", "coordinates": _swapped(ROAD)}, {})])
    hf = Heightfield(np.zeros((31, 30), np.float32), 1000.0, (0.0, 0.0), None, {"georef": JACKSBORO})
    with pytest.raises(RenderError, match=r"roads\.geojson: none of its features lies on the terrain.*swapped") as info:
        drawings_for(hf, BuiltinRenderer(overlays=(Overlay(str(path)),)))
    assert info.value.retryable is False
    path.write_text(path.read_text().replace("36.5, -84.3", "-84.3, 36.5"))  # one point back on the terrain
    assert len(drawings_for(hf, BuiltinRenderer(overlays=(Overlay(str(path)),))).segments) == 2
