"""Linear light to display code values, and RGB to Y'CbCr, against the standards' own equations."""
from __future__ import annotations

import numpy as np
import pytest

from delivery.colour import coded_frame, display_rgb, frame_planes, pack_stereo, picture, to_display
from delivery.errors import DeliveryInputError, DeliverySpecError
from projections.imageio import read_image, write_image


def test_bt709_oetf_by_its_equation():
    L = np.array([0.0, 0.01, 0.018, 0.18, 0.5, 1.0, 2.0, -1.0, np.nan])
    V = to_display(L, "bt709")
    # Rec. ITU-R BT.709-6, item 1.2: V = 4.5 L for L < 0.018, else 1.099 L^0.45 - 0.099.
    assert V[1] == pytest.approx(0.045)
    assert V[3] == pytest.approx(1.099 * 0.18 ** 0.45 - 0.099) and V[3] == pytest.approx(0.4090, abs=1e-4)
    assert V[5] == pytest.approx(1.0) and V[6] == 1.0 and V[7] == 0.0 and V[8] == 0.0
    assert abs(4.5 * 0.018 - (1.099 * 0.018 ** 0.45 - 0.099)) < 1e-3  # the two pieces meet
    assert np.all(np.diff(V[:7]) >= 0)


def test_srgb_by_its_equation():
    V = to_display(np.array([0.002, 0.5, 1.0]), "srgb")
    assert V[0] == pytest.approx(12.92 * 0.002)
    assert V[1] == pytest.approx(1.055 * 0.5 ** (1 / 2.4) - 0.055) and V[1] == pytest.approx(0.7354, abs=1e-4)
    assert V[2] == pytest.approx(1.0)
    with pytest.raises(DeliverySpecError, match="unknown transfer"):
        to_display(V, "pq")


def _bt709(rgb: np.ndarray, bits: int, full: bool) -> np.ndarray:
    """Y'CbCr of display R'G'B' (0..1) by BT.709's matrix (Kr 0.2126, Kb 0.0722) and quantisation (BT.709 item 3)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    y = 0.2126 * r + 0.7152 * g + 0.0722 * b
    cb, cr = (b - y) / 1.8556, (r - y) / 1.5748
    scale = 2 ** (bits - 8)
    if full:
        top = 2 ** bits - 1
        return np.stack([y * top, 128 * scale + cb * top, 128 * scale + cr * top], -1)
    return np.stack([(16 + 219 * y) * scale, (128 + 224 * cb) * scale, (128 + 224 * cr) * scale], -1)


COLOURS = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255], [0, 0, 0], [128, 128, 128],
                    [200, 120, 30], [12, 80, 240]], np.uint8)


@pytest.mark.parametrize("pix_fmt,bits", [("yuv444p", 8), ("yuv444p10le", 10)])
@pytest.mark.parametrize("colour_range", ["limited", "full"])
def test_swscale_uses_the_bt709_matrix(pix_fmt, bits, colour_range):
    codes = np.repeat(COLOURS[None], 4, axis=0)  # 4 rows of 8 colours
    frame = coded_frame(codes, pix_fmt, colour_range)
    got = np.stack([p[0] for p in frame_planes(frame)], -1).astype(np.float64)
    want = _bt709(COLOURS / 255.0, bits, colour_range == "full")
    want = np.clip(want, 0, 2 ** bits - 1)
    assert np.max(np.abs(got - want)) <= 1.0 * 2 ** (bits - 8), (got, want)
    # BT.601's matrix would put red's luma near 81 (8-bit limited), not BT.709's 63: the check can tell them apart.
    if colour_range == "limited":
        assert abs(got[0, 0] / 2 ** (bits - 8) - (16 + 219 * 0.2126)) <= 1.0


def test_frames_are_tagged_bt709():
    frame = coded_frame(COLOURS[None], "yuv444p", "limited", transfer="srgb")
    assert (int(frame.color_primaries), int(frame.color_trc), int(frame.colorspace), int(frame.color_range)) \
        == (1, 13, 1, 1)
    rgb = coded_frame(COLOURS[None], "gbrp16le", "full", transfer="bt709")
    assert (int(rgb.colorspace), int(rgb.color_range), int(rgb.color_trc)) == (0, 2, 1)


def test_8bit_png_to_srgb_is_untouched(png_frames):
    import OpenImageIO as oiio

    raw = np.asarray(oiio.ImageBuf(png_frames[3]).get_pixels(oiio.UINT8))
    assert np.array_equal(picture(png_frames[3], transfer="srgb", bits=8), raw[..., :3])


def test_16bit_png_to_srgb_is_untouched(png16_frames):
    import OpenImageIO as oiio

    raw = np.asarray(oiio.ImageBuf(png16_frames[2]).get_pixels(oiio.UINT16))
    got = picture(png16_frames[2], transfer="srgb", bits=16)
    assert got.dtype == np.uint16 and np.array_equal(got, raw[..., :3])


def test_linear_exr_goes_through_the_transfer_once(exr_frames):
    linear = read_image(exr_frames[5]).pixels
    for transfer in ("srgb", "bt709"):
        want = np.round(to_display(linear, transfer) * 65535).astype(np.uint16)
        assert np.array_equal(picture(exr_frames[5], transfer=transfer, bits=16), want)


def test_srgb_png_to_bt709_goes_through_linear(png_frames):
    code = picture(png_frames[0], transfer="bt709", bits=16).astype(np.float64) / 65535
    srgb = read_image(png_frames[0]).pixels[..., :3].astype(np.float64)
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    assert np.max(np.abs(code - to_display(linear, "bt709"))) < 1e-4


def test_straight_alpha_is_composited_over_black(tmp_path):
    path = str(tmp_path / "rim.png")
    rgba = np.zeros((2, 2, 4), np.float32)
    rgba[...] = (0.8, 0.8, 0.8, 0.5)
    rgba[0, 0, 3] = 0.0
    write_image(path, rgba, ("R", "G", "B", "A"), bits=8)  # code values as given: straight alpha
    got = picture(path, transfer="srgb", bits=8)
    v = round(0.8 * 255) / 255
    lin = ((v + 0.055) / 1.055) ** 2.4 * (128 / 255)
    assert got[0, 0].tolist() == [0, 0, 0]
    assert abs(int(got[1, 1, 0]) - round(to_display(np.array(lin), "srgb") * 255)) <= 0
    # Premultiplied EXR colour is already "over black": it only gets the transfer.
    px = np.array([[[0.25, 0.25, 0.25, 0.5]]], np.float32)
    assert display_rgb(px, ("R", "G", "B", "A"), linear=True, transfer="srgb")[0, 0, 0] == pytest.approx(
        to_display(np.array(0.25), "srgb"))


def test_stereo_packing():
    left, right = np.zeros((4, 6, 3)), np.ones((4, 6, 3))
    sbs = pack_stereo([left, right], "side_by_side")
    assert sbs.shape == (4, 12, 3) and sbs[:, :6].max() == 0 and sbs[:, 6:].min() == 1
    tb = pack_stereo([left, right], "top_bottom")
    assert tb.shape == (8, 6, 3) and tb[:4].max() == 0 and tb[4:].min() == 1
    with pytest.raises(DeliverySpecError, match="differ in size"):
        pack_stereo([left, np.ones((4, 5, 3))], "top_bottom")
    with pytest.raises(DeliverySpecError, match="needs 2 views"):
        pack_stereo([left], "side_by_side")


def test_a_missing_frame_names_its_file(tmp_path):
    with pytest.raises(DeliveryInputError, match="no such file") as info:
        picture(str(tmp_path / "f0001.exr"), transfer="srgb", bits=8)
    assert info.value.path.endswith("f0001.exr")


def test_integer_route_equals_the_float_route(png_frames, png16_frames):
    from delivery.colour import quantise

    for path in (png_frames[4], png16_frames[4]):
        image = read_image(path)
        for bits in (8, 16):
            if path in png16_frames and bits == 8:
                continue
            by_float = quantise(display_rgb(image.pixels, image.channels, linear=False, transfer="srgb"), bits)
            assert np.array_equal(picture(path, transfer="srgb", bits=bits), by_float), (path, bits)
