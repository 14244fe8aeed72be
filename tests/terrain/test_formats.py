"""Heightfield formats: the real sunset.ter decoded by hand, round trips, orientation, errors."""
from __future__ import annotations

from pathlib import Path

import json
import os
import pickle
import struct

import numpy as np
import pytest

from projections.imageio import read_image
from terrain import Heightfield, TerrainFormatError, read_heightfield, read_info, write_heightfield
from terrain.formats import FORMATS, format_for
from terrain.formats.ter import read_ter, ter_quantisation, write_ter
from terrain.formats.xyz import read_points, write_points

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


@pytest.fixture(scope="module")
def sunset() -> Heightfield:
    return read_heightfield(SUNSET)


def _ramp(ny=5, nx=7, spacing=10.0, origin=(100.0, -50.0)) -> Heightfield:
    rng = np.random.default_rng(0)
    z = (np.arange(ny)[:, None] * 100.0 + np.arange(nx)[None, :] + rng.uniform(-0.4, 0.4, (ny, nx))).astype(np.float32)
    return Heightfield(z, spacing, origin)


# --- .ter -----------------------------------------------------------------


def test_sunset_values_match_bytes_decoded_by_hand(sunset):
    raw = open(SUNSET, "rb").read()
    assert raw[:16] == b"TERRAGENTERRAIN "
    a = raw.index(b"ALTW")
    hs = int.from_bytes(raw[a + 4 : a + 6], "little", signed=True)
    bh = int.from_bytes(raw[a + 6 : a + 8], "little", signed=True)
    assert (hs, bh) == (63, 1)  # as the samples README says
    data = a + 8
    for row, col in [(0, 0), (0, 1), (128, 200), (256, 0), (256, 256), (17, 250)]:
        off = data + 2 * (row * 257 + col)
        v = int.from_bytes(raw[off : off + 2], "little", signed=True)
        assert sunset.heights[row, col] == np.float32((bh + v * hs / 65536) * 30.0)
    # the very first sample is 0x14b4 = 5300
    assert sunset.heights[0, 0] == np.float32((1 + 5300 * 63 / 65536) * 30)


def test_sunset_header_and_range(sunset):
    assert sunset.shape == (257, 257)
    assert sunset.spacing == 30.0
    lo, hi = sunset.height_range()
    assert -898 < lo < -896 and 964 < hi < 966
    assert sunset.metadata["ter_height_scale"] == 63 and sunset.metadata["ter_base_height"] == 1
    assert sunset.metadata["ter_radius_km"] == 6370.0 and sunset.metadata["ter_curve_mode"] == 0


def test_sunset_rewrites_byte_for_byte(sunset, tmp_path):
    out = tmp_path / "s.ter"
    write_heightfield(out, sunset)
    assert out.read_bytes() == open(SUNSET, "rb").read()


def test_ter_writer_uses_int16_range_and_pads_odd_counts(tmp_path):
    hf = Heightfield(np.linspace(-500, 2500, 5 * 3).reshape(3, 5), spacing=20.0)  # odd count: 15
    p = tmp_path / "t.ter"
    write_ter(p, hf)
    raw = p.read_bytes()
    a = raw.index(b"ALTW")
    hs, bh = struct.unpack_from("<hh", raw, a + 4)
    v = np.frombuffer(raw, "<i2", 15, a + 8)
    assert v.min() < -32000 and v.max() > 32000  # uses the range
    assert raw[a + 8 + 30 : a + 8 + 32] == b"\0\0" and raw.endswith(b"EOF ")
    assert len(raw) == a + 8 + 30 + 2 + 4
    assert struct.unpack_from("<3f", raw, raw.index(b"SCAL") + 4) == (20.0, 20.0, 20.0)
    assert struct.unpack_from("<H", raw, raw.index(b"XPTS") + 4)[0] == 5
    assert struct.unpack_from("<H", raw, raw.index(b"YPTS") + 4)[0] == 3
    assert struct.unpack_from("<h", raw, raw.index(b"SIZE") + 4)[0] == 2
    back = read_ter(p)
    step = hs / 65536 * 20.0
    assert np.max(np.abs(back.heights - hf.heights)) <= step / 2 + 1e-3
    # even count: no pad
    write_ter(p, Heightfield(np.zeros((2, 4)), spacing=1.0))
    raw = p.read_bytes()
    assert len(raw) == raw.index(b"ALTW") + 8 + 16 + 4


def test_ter_quantisation_is_tight():
    hs, base = ter_quantisation(-29.9, 32.2)
    assert (hs, base) == (63, 1)
    for lo, hi in [(0.0, 0.001), (-100.0, 100.0), (5.0, 5.0), (-3000.0, 30000.0)]:
        hs, base = ter_quantisation(lo, hi)
        assert (base - lo) * 65536 / hs <= 32768 + 1e-6 and (hi - base) * 65536 / hs <= 32767 + 1e-6
        if hs > 1:  # one less would not fit
            assert (base - lo) * 65536 / (hs - 1) > 32768 or (hi - base) * 65536 / (hs - 1) > 32767


def test_ter_chunks_in_any_order_and_defaults(tmp_path):
    # SIZE only (square), no SCAL/CRAD/CRVM: defaults 30 m; CRVM before SIZE is allowed
    vals = np.array([[0, 1000], [-1000, 32767]], "<i2")
    body = b"TERRAGENTERRAIN " + b"CRVM" + struct.pack("<I", 1) + b"SIZE" + struct.pack("<hxx", 1)
    body += b"ALTW" + struct.pack("<hh", 100, -2) + vals.tobytes() + b"EOF "
    p = tmp_path / "min.ter"
    p.write_bytes(body)
    hf = read_ter(p)
    expect = (-2 + vals.astype(float) * 100 / 65536) * 30.0
    assert np.array_equal(hf.heights, expect.astype(np.float32))
    assert hf.spacing == 30.0 and hf.metadata["ter_curve_mode"] == 1


@pytest.mark.parametrize("cut", [10, 20, 60, 81, 1000, 132180, 132183])
def test_truncated_ter_names_file_and_problem(tmp_path, cut):
    p = tmp_path / "cut.ter"
    p.write_bytes(open(SUNSET, "rb").read()[:cut])
    with pytest.raises(TerrainFormatError) as ei:
        read_heightfield(p)
    assert str(p) in str(ei.value)
    assert any(w in ei.value.message for w in ("truncated", "EOF", "not a Terragen"))


def test_foreign_file_with_ter_extension(tmp_path):
    p = tmp_path / "photo.ter"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(TerrainFormatError, match="not a Terragen file"):
        read_heightfield(p)
    p.write_bytes(b"TERRAGENWORLD2  " + bytes(100))
    with pytest.raises(TerrainFormatError, match="not a terrain"):
        read_heightfield(p)


def test_ter_info_is_cheap_and_agrees(sunset):
    info = read_info(SUNSET)
    assert info.shape == (257, 257) and info.spacing == 30.0 and info.format == "ter"
    lo, hi = sunset.height_range()
    assert info.height_range == pytest.approx((lo, hi), abs=1e-4)
    assert "HeightScale 63" in info.describe()


# --- image formats --------------------------------------------------------


def test_exr_round_trip_exact_with_geometry_and_nodata(tmp_path):
    hf = _ramp()
    mask = np.zeros(hf.shape, bool)
    mask[2, 3] = True
    hf = Heightfield(hf.heights, 12.5, (1000.0, 2000.0), mask)
    p = tmp_path / "h.exr"
    write_heightfield(p, hf)
    back = read_heightfield(p)
    assert back.spacing == 12.5 and back.origin == (1000.0, 2000.0)
    assert np.array_equal(back.nodata, mask)
    assert np.array_equal(back.heights[~mask], hf.heights[~mask])


@pytest.mark.parametrize("ext", ["exr", "png", "tif", "asc"])
def test_image_formats_store_north_first(tmp_path, ext):
    hf = _ramp()  # heights grow with the row (northwards) by 100 per row
    p = tmp_path / f"h.{ext}"
    write_heightfield(p, hf)
    if ext == "asc":
        first = [float(v) for v in p.read_text().splitlines()[6].split()]
        assert first == pytest.approx(hf.heights[-1].tolist(), abs=1e-3)
    else:
        top = read_image(p).pixels[0, :, 0]
        bottom = read_image(p).pixels[-1, :, 0]
        assert top.mean() > bottom.mean()  # row 0 of the image is the north edge
    assert np.allclose(read_heightfield(p).heights, hf.heights, atol=0.01)


@pytest.mark.parametrize("ext", ["png", "tif", "tiff"])
def test_16bit_round_trip_within_quantisation(sunset, tmp_path, ext):
    p = tmp_path / f"s.{ext}"
    write_heightfield(p, Heightfield(sunset.heights, 30.0, (5.0, 7.0)))
    back = read_heightfield(p)
    lo, hi = sunset.height_range()
    assert np.max(np.abs(back.heights - sunset.heights)) <= (hi - lo) / 131070 + 1e-3
    assert back.height_range() == pytest.approx((lo, hi), abs=1e-3)
    assert back.origin == (5.0, 7.0) and back.spacing == 30.0
    img = read_image(p, dtype=np.uint16)
    assert img.pixels.dtype == np.uint16 and img.pixels.shape == (257, 257, 1)
    assert json.loads(img.metadata["ImageDescription"])["height_min"] == lo


def test_16bit_nodata_and_sidecar(tmp_path):
    hf = _ramp()
    mask = np.zeros(hf.shape, bool)
    mask[0, 0] = True
    write_heightfield(tmp_path / "m.png", Heightfield(hf.heights, 10.0, (0, 0), mask))
    back = read_heightfield(tmp_path / "m.png")
    assert np.array_equal(back.nodata, mask)
    assert np.allclose(back.heights[~mask], hf.heights[~mask], atol=(hf.heights.max() - hf.heights.min()) / 131068)
    # an image written by another tool (no description): the sidecar gives the range
    from projections.imageio import write_image

    write_image(tmp_path / "foreign.png", np.array([[0, 65535], [32768, 65535]], np.uint16), channels=("Y",), bits=16)
    assert read_heightfield(tmp_path / "foreign.png").metadata.get("height_range_assumed")
    (tmp_path / "foreign.png.json").write_text(json.dumps({"height_min": -10, "height_max": 10, "spacing": 2}))
    f = read_heightfield(tmp_path / "foreign.png")
    assert f.spacing == 2.0
    assert f.heights[1].tolist() == pytest.approx([-10.0, 10.0]) and f.heights[0, 0] == pytest.approx(32768 / 65535 * 20 - 10)
    f = read_heightfield(tmp_path / "foreign.png", height_range=(0, 1))
    assert f.heights.max() == 1.0


# --- text and raw ---------------------------------------------------------


def test_asc_round_trip_exact_and_hand_written(tmp_path):
    hf = _ramp(origin=(100.0, -50.0))
    p = tmp_path / "g.asc"
    write_heightfield(p, hf)
    back = read_heightfield(p)
    assert np.array_equal(back.heights, hf.heights) and back.origin == hf.origin and back.spacing == hf.spacing
    p.write_text("NCOLS 3\nnrows 2\nxllcenter 10\nyllcorner 0\ncellsize 5\nnodata_value -1\n1 2 -1\n4 5 6\n")
    g = read_heightfield(p)
    assert g.origin == (10.0, 2.5)
    assert g.heights[0].tolist() == [4.0, 5.0, 6.0]  # last text row is the south edge
    assert g.nodata.tolist() == [[False, False, False], [False, False, True]]


def test_asc_errors_name_line(tmp_path):
    p = tmp_path / "bad.asc"
    p.write_text("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize ten\n")
    with pytest.raises(TerrainFormatError, match="line 5: cellsize expects a number"):
        read_heightfield(p)
    p.write_text("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4\n")
    with pytest.raises(TerrainFormatError, match="expected 3×2 = 6 values, found 4"):
        read_heightfield(p)


def test_r16_round_trip_and_sidecar(sunset, tmp_path):
    p = tmp_path / "s.r16"
    write_heightfield(p, sunset)
    assert os.path.getsize(p) == 257 * 257 * 2
    lo, hi = sunset.height_range()
    back = read_heightfield(p)
    assert np.max(np.abs(back.heights - sunset.heights)) <= (hi - lo) / 131070 + 1e-3
    # first bytes are the north-west corner
    assert int.from_bytes(p.read_bytes()[:2], "little") == round((sunset.heights[-1, 0] - lo) / (hi - lo) * 65535)
    os.unlink(str(p) + ".json")
    bare = read_heightfield(p, height_range=(lo, hi))
    assert bare.shape == (257, 257) and np.allclose(bare.heights, back.heights, atol=1e-3)
    p.write_bytes(bytes(2 * 6))
    with pytest.raises(TerrainFormatError, match="not a square grid"):
        read_heightfield(p)


def test_xyz_points_and_grid(tmp_path):
    hf = _ramp(origin=(0.5, 1.5))
    p = tmp_path / "g.xyz"
    write_heightfield(p, hf)
    back = read_heightfield(p)
    assert np.array_equal(back.heights, hf.heights) and back.origin == (0.5, 1.5) and back.spacing == 10.0
    p2 = tmp_path / "pts.csv"
    p2.write_text("x,y,z\n# spot heights\n0,0,1.5\n3.25,1,2\n")
    assert read_points(p2).tolist() == [[0.0, 0.0, 1.5], [3.25, 1.0, 2.0]]
    p2.write_text("0 0 1\n1 0 1\n0 1 1\n0.37 0.5 1\n")
    with pytest.raises(TerrainFormatError, match="scattered"):
        read_heightfield(p2)
    pts = np.random.default_rng(1).uniform(0, 1000, (50, 3))
    write_points(tmp_path / "r.xyz", pts)
    assert np.array_equal(read_points(tmp_path / "r.xyz"), pts)


# --- everything to everything ---------------------------------------------


@pytest.mark.parametrize("ext", sorted({f.extensions[0] for f in FORMATS.values() if f.writes} - {".gtif"}))
def test_round_trip_every_format(sunset, tmp_path, ext):
    p = tmp_path / f"s{ext}"
    write_heightfield(p, sunset)
    back = read_heightfield(p)
    lo, hi = sunset.height_range()
    tol = {".ter": 63 / 65536 * 30 / 2, ".png": (hi - lo) / 131070, ".tif": (hi - lo) / 131070, ".r16": (hi - lo) / 131070}.get(ext, 0.0)
    assert back.shape == sunset.shape and back.spacing == 30.0
    assert np.max(np.abs(back.heights - sunset.heights)) <= tol + 1e-3
    info = read_info(p)
    assert info.shape == (257, 257) and info.height_range == pytest.approx((lo, hi), abs=tol + 1e-3)


def test_unknown_extension_and_missing_file(tmp_path):
    with pytest.raises(TerrainFormatError, match="unknown heightfield extension '.foo'"):
        format_for("a.foo")
    with pytest.raises(TerrainFormatError, match="no such file"):
        read_heightfield(tmp_path / "none.ter")


def test_failed_write_leaves_no_file_and_keeps_old_one(tmp_path):
    bad = Heightfield(np.array([[0.0, np.nan], [1.0, 2.0]]))
    for ext in ("ter", "asc", "png", "r16"):
        p = tmp_path / f"x.{ext}"
        with pytest.raises(TerrainFormatError, match="NaN|finite"):
            write_heightfield(p, bad)
        assert not p.exists()
    p = tmp_path / "keep.ter"
    write_heightfield(p, _ramp())
    before = p.read_bytes()
    with pytest.raises(TerrainFormatError):
        write_heightfield(p, Heightfield(np.full((2, 2), 5e7)))  # beyond .ter's int16 range
    assert p.read_bytes() == before
    assert [f for f in os.listdir(tmp_path) if f.endswith(".tmp")] == []


def test_geotiff_without_rasterio_says_so(tmp_path):
    pytest.importorskip  # rasterio is an optional extra; this checks the message when it is absent
    try:
        import rasterio  # noqa: F401
    except ImportError:
        with pytest.raises(TerrainFormatError, match="rasterio"):
            write_heightfield(tmp_path / "a.gtif", _ramp())
        assert not (tmp_path / "a.gtif").exists()
    else:
        write_heightfield(tmp_path / "a.gtif", _ramp())
        assert np.array_equal(read_heightfield(tmp_path / "a.gtif").heights, _ramp().heights)


def test_errors_pickle():
    from terrain import TerrainParameterError

    e = TerrainFormatError("a.ter", "truncated")
    e2 = pickle.loads(pickle.dumps(e))
    assert (e2.path, e2.message, str(e2)) == ("a.ter", "truncated", "a.ter: truncated")
    p = pickle.loads(pickle.dumps(TerrainParameterError("gain", "must be > 0")))
    assert (p.name, p.message, str(p)) == ("gain", "must be > 0", "gain: must be > 0") and isinstance(p, ValueError)
    info = read_info(SUNSET)
    assert pickle.loads(pickle.dumps(info)) == info


def test_heightfield_coordinates_and_bilinear_height():
    hf = Heightfield(np.array([[0.0, 10.0, 20.0], [30.0, 40.0, 50.0]]), spacing=5.0, origin=(100.0, 200.0))
    xs, ys = hf.coordinates()
    assert xs.tolist() == [100.0, 105.0, 110.0] and ys.tolist() == [200.0, 205.0]
    # z = 2x' + 6y' in metres from the origin is exactly bilinear
    assert hf.height_at(107.5, 202.5) == pytest.approx(2 * 7.5 + 6 * 2.5)
    assert hf.height_at(np.array([100.0, 110.0]), 205.0).tolist() == [30.0, 50.0]
    assert np.isnan(hf.height_at(99.0, 200.0))
    holes = Heightfield(hf.heights, 5.0, (0, 0), np.array([[True, False, False], [False, False, False]]))
    assert np.isnan(holes.height_at(1.0, 1.0)) and holes.height_at(7.5, 2.5) == pytest.approx(30.0)
    assert "3x2 points" in repr(hf)


def test_written_files_get_the_usual_mode(tmp_path):
    p = tmp_path / "m.ter"
    write_heightfield(p, _ramp())
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == 0o666 & ~mask


def test_exr_with_several_channels_picks_z(tmp_path):
    from projections.imageio import write_image

    z = np.arange(12, dtype=np.float32).reshape(3, 4)
    write_image(tmp_path / "depth.exr", np.stack([z * 0, z, z * 2], -1), channels=("A", "Z", "G"))
    assert np.array_equal(read_heightfield(tmp_path / "depth.exr").heights, z[::-1])


# --- one reader path for data, info and validation (issue 12) ---------------------------------------------

def _ter(header: bytes, values: np.ndarray, *, pad: bytes | None = None, eof: bytes = b"EOF ") -> bytes:
    n = values.size
    pad = (b"\0\0" if n % 2 else b"") if pad is None else pad
    return b"TERRAGENTERRAIN " + header + b"ALTW" + struct.pack("<hh", 100, 0) + values.astype("<i2").tobytes() + pad + eof


def _readers(p):
    """What each entry point says about a file: the data reader, info, and the validation probe."""
    from terrain.formats import probe_heightfield
    from terrain.sources import FileSource

    out = []
    for fn in (read_heightfield, read_info, probe_heightfield):
        try:
            fn(p)
            out.append("ok")
        except TerrainFormatError as exc:
            out.append(exc.message)
    problems = FileSource(path=str(p)).validate()
    out.append(problems[0][1].split(": ", 1)[1] if problems else "ok")
    return out


def test_a_header_claiming_more_than_the_file_holds_is_refused_before_allocating(tmp_path):
    import resource
    import time

    p = tmp_path / "huge.ter"
    p.write_bytes(b"TERRAGENTERRAIN " + b"SIZE" + struct.pack("<hxx", 32767) + b"XPTS" + struct.pack("<Hxx", 65535)
                  + b"YPTS" + struct.pack("<Hxx", 32768) + b"ALTW" + struct.pack("<hh", 1, 0) + bytes(64))
    _readers(SUNSET)  # imports done
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    said = _readers(p)
    assert time.perf_counter() - t < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # KiB: nowhere near 4 GiB
    assert len(set(said)) == 1 and said[0].startswith("truncated: ALTW claims 2,147,450,880 heights (65535×32768")


@pytest.mark.parametrize("case", ["no EOF", "no pad", "wrong marker", "trailing bytes"])
def test_info_convert_and_validate_agree_on_the_end_of_the_data(tmp_path, case):
    vals = np.arange(9).reshape(3, 3)  # odd count: two pad bytes before EOF
    data = {"no EOF": _ter(b"SIZE" + struct.pack("<hxx", 2), vals, eof=b""),
            "no pad": _ter(b"SIZE" + struct.pack("<hxx", 2), vals, pad=b""),
            "wrong marker": _ter(b"SIZE" + struct.pack("<hxx", 2), vals, eof=b"END "),
            "trailing bytes": _ter(b"SIZE" + struct.pack("<hxx", 2), vals) + b"junk after the end"}[case]
    p = tmp_path / "t.ter"
    p.write_bytes(data)
    said = _readers(p)
    assert len(set(said)) == 1, said  # before: info accepted what convert refused
    if case == "trailing bytes":
        assert said == ["ok"] * 4
    else:
        assert "no 'EOF ' marker after the elevation data and its 2 pad bytes at byte" in said[0]
    if case == "no pad":
        assert "pad bytes after an odd number of heights are missing" in said[0]


def test_a_long_header_is_read_in_full_not_called_truncated(tmp_path):
    header = b"SIZE" + struct.pack("<hxx", 2) + (b"CRVM" + struct.pack("<I", 0)) * 100  # 800 bytes of chunks
    p = tmp_path / "long.ter"
    p.write_bytes(_ter(header, np.arange(9).reshape(3, 3)))
    assert _readers(p) == ["ok"] * 4
    assert read_info(p).shape == (3, 3) and read_heightfield(p).heights[2, 2] == pytest.approx(8 * 100 / 65536 * 30)


@pytest.mark.parametrize("scal", [(1e30, 1e30, 1e30), (30.0, 30.0, 3e38), (30.0, 30.0, float("nan")), (0.0, 0.0, 30.0)])
def test_an_absurd_scal_is_an_error_about_the_input(tmp_path, scal):
    src = tmp_path / "scal.ter"
    src.write_bytes(_ter(b"SIZE" + struct.pack("<hxx", 2) + b"SCAL" + struct.pack("<3f", *scal), np.arange(9).reshape(3, 3)))
    said = _readers(src)
    assert len(set(said)) == 1 and "SCAL" in said[0] and "outside the expected range" in said[0]
    from terrain.formats import convert

    with pytest.raises(TerrainFormatError) as ei:
        convert(src, tmp_path / "out.ter")
    assert ei.value.path == str(src) and not (tmp_path / "out.ter").exists()  # before: it blamed out.ter


@pytest.mark.parametrize("ext", ["exr", "png", "tif", "asc", "r16", "xyz", "ter"])
def test_every_writer_refuses_heights_that_are_nan_without_being_no_data(tmp_path, ext):
    z = np.ones((4, 5), np.float32)
    z[2, 3] = np.nan
    out = tmp_path / f"nan.{ext}"
    with pytest.raises(TerrainFormatError, match=r"1 height is NaN or infinite without being marked no-data \(first "
                                                 r"at row 2, column 3\)|NaN or infinity"):
        write_heightfield(out, Heightfield(z, 10.0))
    assert not out.exists()
    fmt = format_for(out)
    with pytest.raises(TerrainFormatError):  # the format's own writer too, called directly
        fmt.write(str(out), Heightfield(z, 10.0))
    assert not out.exists()
    if fmt.keeps_nodata:  # marked as no-data, the same heights are fine
        write_heightfield(out, Heightfield(z, 10.0, nodata=np.isnan(z)))
        assert read_heightfield(out).nodata[2, 3]


@pytest.mark.parametrize("ext", ["exr", "png", "r16", "asc"])
def test_validation_probes_other_formats_cheaply_and_as_their_readers_do(tmp_path, sunset, ext):
    good = tmp_path / f"good.{ext}"
    write_heightfield(good, sunset)
    assert _readers(good) == ["ok"] * 4
    bad = tmp_path / f"bad.{ext}"
    bad.write_bytes(good.read_bytes()[: 40 if ext != "r16" else 1000])
    if os.path.exists(str(good) + ".json"):
        with open(str(bad) + ".json", "w") as fh:
            fh.write(open(str(good) + ".json").read())
    said = _readers(bad)
    assert said[2] != "ok" and said[3] != "ok" and said[0] != "ok", said


def test_an_hgt_tile_as_a_plain_heightfield_is_reprojected_like_a_lonlat_geotiff(tmp_path):
    # an SRTM tile is lon/lat: read as a plain grid it would be stretched, so it goes through terrain.geo's
    # read_dem (UTM zone of its centre) as a lon/lat GeoTIFF does; writing one is refused naming the output
    from scipy.interpolate import RegularGridInterpolator

    from terrain.errors import TerrainFormatError
    from terrain.formats import format_for, probe_heightfield
    from terrain.geo import write_hgt

    rows, cols = np.mgrid[0:1201, 0:1201]
    tile = tmp_path / "N36W085.hgt"
    write_hgt(tile, (1000 + cols - rows).astype(np.int16))  # linear in lon/lat: 1 m per 3″ east, −1 m per 3″ north
    probe_heightfield(tile)
    hf = read_heightfield(tile)
    g = hf.metadata["georef"]
    assert g.crs == "EPSG:32616" and hf.origin == (0.0, 0.0) and hf.spacing == pytest.approx(74.5, abs=1.0)
    lon = np.array([-84.9, -84.5, -84.1])
    lat = np.array([36.2, 36.5, 36.8])
    x, y = g.to_local(lon, lat)
    ny, nx = hf.shape
    at = RegularGridInterpolator((np.arange(ny) * hf.spacing, np.arange(nx) * hf.spacing), hf.heights)
    truth = 1000 + (lon + 85) * 1200 - (37 - lat) * 1200
    np.testing.assert_allclose(at(np.column_stack([y, x])), truth, atol=0.5)
    (tmp_path / "N36W085b.hgt").write_bytes(b"\0" * 10)
    with pytest.raises(TerrainFormatError, match=r"N36W085b\.hgt: an SRTM \.hgt tile is"):
        probe_heightfield(tmp_path / "N36W085b.hgt")
    assert not format_for(tile).writes
    with pytest.raises(TerrainFormatError, match=r"out\.hgt: cannot write \.hgt"):
        write_heightfield(tmp_path / "out.hgt", hf)
    assert not (tmp_path / "out.hgt").exists()
