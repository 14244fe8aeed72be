"""Contour labels: on their contour at their elevation, along the line, in a gap, never on a tight bend;
index contours every 5th interval. Checked against a cone of known circles, the real jacksboro DEM and
the SVG/PNG files as written."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import matplotlib.cbook
import numpy as np
import pytest

from projections.imageio import read_image
from terrain.contours import (CHAR_WIDTH, STRAY, contour_lines, cut_gaps, label_contours, write_contour_map,
                              write_contours_svg)
from terrain.errors import TerrainError
from terrain.heightfield import Heightfield

NS = {"s": "http://www.w3.org/2000/svg"}


def cone(n=161, spacing=1.0, centre=(300.0, -200.0)):
    """z = distance from ``centre``: the contour at level L is the circle of radius L."""
    c = (n - 1) / 2 * spacing
    y, x = np.mgrid[0:n, 0:n] * spacing - c
    return Heightfield(np.hypot(x, y).astype(np.float32), spacing, (centre[0] - c, centre[1] - c)), np.array(centre)


def jacksboro() -> Heightfield:
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    return Heightfield(dem["elevation"][::-1].astype(np.float32), spacing=90.0)


def direction_difference(a: float, b: float) -> float:
    """Degrees between two undirected line directions."""
    d = (a - b) % 180.0
    return min(d, 180.0 - d)


def svg_labels_and_paths(path, cs, width):
    """(level, x m, y m, angle°) of each <text>, and level → list of (p, 2) pieces in metres, from the file."""
    root = ET.parse(path).getroot()
    xmin, ymin, xmax, ymax = cs.extent
    k = width / (xmax - xmin)
    texts = []
    for t in root.iter("{http://www.w3.org/2000/svg}text"):
        px, py = float(t.get("x")), float(t.get("y"))
        rot = t.get("transform")
        angle = -float(rot[len("rotate("):].split()[0])
        assert t.text == t.get("data-level")
        texts.append((float(t.get("data-level")), xmin + px / k, ymax - py / k, angle))
    paths = {}
    for p in root.iter("{http://www.w3.org/2000/svg}path"):
        pieces = []
        for part in p.get("d").split("M")[1:]:
            xy = np.array([[float(v) for v in q.split(",")] for q in part.strip().rstrip("Z").split()])
            pieces.append(np.column_stack([xmin + xy[:, 0] / k, ymax - xy[:, 1] / k]))
        paths[float(p.get("data-level"))] = (pieces, p.get("stroke-width"))
    return texts, paths


def test_labels_on_a_cone_sit_on_their_circle_along_it():
    hf, centre = cone()
    cs = contour_lines(hf, interval=5.0)
    size = 3.0
    labels = label_contours(cs, size=size, which="all", spacing=60.0)
    assert len(labels) > 20
    for lab in labels:
        assert lab.text == f"{lab.level:g}"
        # on the contour: the bilinear terrain's height at the label is its level (a vertex on a grid edge)
        assert float(hf.height_at(lab.x, lab.y)) == pytest.approx(lab.level, abs=1e-4)
        r = math.hypot(lab.x - centre[0], lab.y - centre[1])
        assert r == pytest.approx(lab.level, abs=0.05)  # on the circle of that radius
        radial = math.degrees(math.atan2(lab.y - centre[1], lab.x - centre[0]))
        assert direction_difference(lab.angle, radial + 90.0) < 2.0  # along the line: tangent to the circle
        assert -90.0 < lab.angle <= 90.0  # reads left to right
    # not on tight bends: a label of length L fits a circle only when its sagitta r(1 − cos(L/2r)) ≤ STRAY·size
    labelled = {lab.level for lab in labels}
    for level in cs.levels[cs.levels > 0]:
        length = CHAR_WIDTH * size * (len(f"{level:g}") + 2)
        sag = level * (1 - math.cos(length / (2 * level)))
        if sag > 1.05 * STRAY * size:
            assert level not in labelled, level
    assert 5.0 not in labelled and 10.0 not in labelled and 40.0 in labelled
    # clear of each other
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= (a.length + b.length) / 2


def test_gaps_are_cut_under_each_label_and_nowhere_else():
    hf, centre = cone()
    cs = contour_lines(hf, levels=[50.0, 70.0])  # closed circles
    labels = label_contours(cs, size=4.0, which="all", spacing=120.0)
    gapped = cut_gaps(cs, labels)
    for k in range(2):
        mine = [l for l in labels if l.k == k]
        assert mine
        # the length removed is the labels' lengths; a closed circle cut n times is n open pieces
        assert cs.length(k) - gapped.length(k) == pytest.approx(sum(l.length for l in mine), rel=1e-3)
        assert len(gapped.lines[k]) == len(mine)
        pts = np.concatenate(gapped.lines[k])
        for lab in mine:
            d = np.hypot(pts[:, 0] - lab.x, pts[:, 1] - lab.y)
            assert d.min() >= 0.49 * lab.length  # nothing of the line is left under the text
        for piece in gapped.lines[k]:  # what is left is still the contour (marching squares' chords: ±2 mm)
            np.testing.assert_allclose(hf.height_at(piece[:, 0], piece[:, 1]), cs.levels[k], atol=3e-3)


def test_index_contours_are_every_fifth_interval_and_only_they_are_labelled(tmp_path):
    hf, _ = cone()
    for base, expect in ((0.0, {0.0, 50.0, 100.0}), (5.0, {5.0, 55.0, 105.0})):
        cs = contour_lines(hf, interval=10.0, base=base)
        placed = write_contours_svg(tmp_path / "c.svg", cs, width=800, labels="index", label_size=12)
        texts, paths = svg_labels_and_paths(tmp_path / "c.svg", cs, 800)
        heavy = {lev for lev, (_, w) in paths.items() if w == "1.6"}
        drawn = {float(v) for v, lines in zip(cs.levels, cs.lines) if lines}
        assert heavy == expect & drawn and len(heavy) >= 2
        assert {lev for lev, (_, w) in paths.items() if w == "0.6"} == drawn - heavy
        assert {t[0] for t in texts} <= heavy and len(texts) == len(placed) > 0
        assert {t[0] for t in texts} == {l.level for l in placed}


def test_svg_labels_on_the_real_dem_lie_on_their_contour_in_their_gap(tmp_path):
    hf = jacksboro()
    cs = contour_lines(hf, interval=20.0)
    width = 1200
    placed = write_contours_svg(tmp_path / "j.svg", cs, width=width, labels="index")
    texts, paths = svg_labels_and_paths(tmp_path / "j.svg", cs, width)
    assert len(texts) == len(placed) >= 10
    k = width / (hf.extent[2] - hf.extent[0])
    for (level, x, y, angle), lab in zip(texts, placed):
        assert level % 100 == 0  # index contours of a 20 m interval
        # on the contour at its elevation (within the file's 0.01 px rounding on a slope)
        slope = np.hypot(*np.gradient(hf.heights.astype(np.float64), hf.spacing)).max()
        assert float(hf.height_at(x, y)) == pytest.approx(level, abs=slope * 0.01 / k + 1e-3)
        # the gap's two ends are on its line, L apart, and the text runs along the chord between them
        pieces, _ = paths[level]
        ends = np.array([p[0] for p in pieces] + [p[-1] for p in pieces])
        d = np.hypot(ends[:, 0] - x, ends[:, 1] - y)
        band = ends[(d <= lab.length / 2 + 0.01 / k) & (d >= 0.85 * lab.length / 2)]
        assert len(band) >= 2
        mids = (band[:, None] + band[None]) / 2  # the gap's two ends: the pair centred on the label
        off = np.hypot(mids[..., 0] - x, mids[..., 1] - y) + np.eye(len(band)) * 1e9
        i, j = np.unravel_index(np.argmin(off), off.shape)
        assert off[i, j] < 0.2 * lab.length
        near = band[[i, j]]
        chord = math.degrees(math.atan2(*(near[1] - near[0])[::-1]))
        assert direction_difference(angle, chord) < 1.0


def test_png_labels_are_drawn_where_they_are_placed(tmp_path):
    hf = jacksboro()
    cs = contour_lines(hf, interval=25.0)
    plain = tmp_path / "plain.png"
    labelled = tmp_path / "labelled.png"
    assert write_contour_map(plain, hf, cs, width=900) == ()
    placed = write_contour_map(labelled, hf, cs, width=900, labels="all", label_size=12)
    assert len(placed) >= 10
    for lab in placed:
        assert float(hf.height_at(lab.x, lab.y)) == pytest.approx(lab.level, abs=1e-3)
    a, b = read_image(plain).pixels, read_image(labelled).pixels
    assert a.shape == b.shape and np.abs(a - b).max() > 0.5  # black text with a white halo


def test_bad_label_settings():
    hf, _ = cone(n=21)
    cs = contour_lines(hf, interval=2.0)
    with pytest.raises(TerrainError, match="labels: expected one of none, index, all"):
        label_contours(cs, size=1.0, which="some")
    with pytest.raises(TerrainError, match="label_size"):
        label_contours(cs, size=0.0)
    assert label_contours(cs, size=1.0, which="none") == ()


def test_cli_labels(tmp_path):
    from pathlib import Path

    from click.testing import CliRunner

    from farm.cli import cli

    sunset = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")
    out = tmp_path / "c.svg"
    res = CliRunner().invoke(cli, ["terrain", "contours", sunset, str(out), "-i", "20", "--labels", "all",
                                   "--label-size", "10", "--width", "800"])
    assert res.exit_code == 0, res.output
    n = len(ET.parse(out).getroot().findall(".//s:text", NS))
    assert n > 20 and f"{n} labels" in res.output
    res = CliRunner().invoke(cli, ["terrain", "contours", sunset, str(tmp_path / "x.svg"), "-i", "20",
                                   "--labels", "some"])
    assert res.exit_code == 2 and "Traceback" not in res.output and not (tmp_path / "x.svg").exists()


def test_contours_of_a_georeferenced_dem_are_written_in_its_crs(tmp_path):
    """GDAL (through read_features) reads the GeoJSON back at the terrain's place: local + offset in its CRS."""
    from pathlib import Path

    from click.testing import CliRunner

    from farm.cli import cli
    from terrain import read_heightfield
    from terrain.geo.vectors import read_features

    tif = Path(__file__).resolve().parents[2] / "examples" / "data" / "jacksboro.tif"
    out = tmp_path / "c.geojson"
    res = CliRunner().invoke(cli, ["terrain", "contours", str(tif), str(out), "-i", "100"])
    assert res.exit_code == 0, res.output
    hf = read_heightfield(str(tif))
    georef = hf.metadata["georef"]
    back = read_features(out, georef)  # the file's own CRS member, reprojected to the terrain's: the identity
    cs = contour_lines(hf, interval=100.0)
    assert len(back.lines) == cs.n_lines
    np.testing.assert_allclose(back.lines[0].xy, cs.lines[next(k for k, ls in enumerate(cs.lines) if ls)][0], atol=2e-3)
    import pyogrio

    assert pyogrio.read_info(str(out))["crs"] == georef.crs
