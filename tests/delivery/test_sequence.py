"""Show-folder image sequences: numbered, exact, 8/16-bit, stereo-packed, replaced whole or not at all."""
from __future__ import annotations

import os

import numpy as np
import OpenImageIO as oiio
import pytest

from delivery import SequenceDeliverable, write_sequence
from delivery.colour import picture, to_display
from delivery.errors import DeliveryInputError
from delivery.sequence import verify_sequence
from projections.files import TEMP_MARK
from projections.imageio import image_format, read_image


def _pixels(path: str, fmt=oiio.UINT8) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(path).get_pixels(fmt))


def _leftovers(root) -> list[str]:
    return [n for n in os.listdir(root) if TEMP_MARK in n]


def test_an_8bit_png_sequence_is_the_frames_exactly(png_frames, tmp_path):
    result = write_sequence(png_frames[:6], tmp_path, SequenceDeliverable(name="aurora"))
    assert result.folder == str(tmp_path / "aurora")
    assert sorted(os.listdir(result.folder)) == [f"aurora_{i:05d}.png" for i in range(6)]
    for src, out in zip(png_frames, result.files):
        assert image_format(out) == "uint8"
        assert np.array_equal(_pixels(out), _pixels(src)[..., :3])  # independent reader, source bytes
    assert not _leftovers(tmp_path)


def test_a_16bit_tiff_sequence_from_linear_exr(exr_frames, tmp_path):
    seq = SequenceDeliverable(name="dome", format="tiff", bits=16)
    result = write_sequence(exr_frames[:3], tmp_path, seq)
    linear = read_image(exr_frames[1]).pixels
    want = np.round(to_display(linear, "srgb") * 65535).astype(np.uint16)
    got = _pixels(result.files[1], oiio.UINT16)
    assert result.files[1].endswith("dome_00001.tif") and image_format(result.files[1]) == "uint16"
    assert np.array_equal(got, want)


def test_stereo_top_bottom_and_scaled_masters(png_frames, tmp_path):
    pairs = list(zip(png_frames[:2], png_frames[10:12]))
    seq = SequenceDeliverable(name="st", stereo="top_bottom")
    out = write_sequence(pairs, tmp_path, seq).files[0]
    img = _pixels(out)
    assert img.shape == (128, 64, 3)
    assert np.array_equal(img[:64], _pixels(png_frames[0])[..., :3])
    assert np.array_equal(img[64:], _pixels(png_frames[10])[..., :3])
    big = write_sequence(png_frames[:2], tmp_path, SequenceDeliverable(name="k1", size=1024)).files[1]
    assert _pixels(big).shape == (1024, 1024, 3)


def test_numbered_by_the_jobs_frames(png_frames, tmp_path):
    seq = SequenceDeliverable(name="s", number_from="frame", pattern="{name}.{frame:04d}")
    result = write_sequence(png_frames[:3], tmp_path, seq, frame_numbers=[101, 102, 103])
    assert [os.path.basename(f) for f in result.files] == ["s.0101.png", "s.0102.png", "s.0103.png"]
    with pytest.raises(DeliveryInputError, match="frame number"):
        write_sequence(png_frames[:3], tmp_path, seq)


def test_an_earlier_show_is_replaced_whole_or_kept(png_frames, wide_frames, tmp_path):
    seq = SequenceDeliverable(name="show")
    write_sequence(png_frames[:5], tmp_path, seq)
    (tmp_path / "show" / "notes.txt").write_text("old")
    # A frame of another size half way: nothing of the new show is left, the old one is untouched.
    with pytest.raises(DeliveryInputError, match="256×128"):
        write_sequence([png_frames[0], wide_frames[0]], tmp_path, seq)
    assert "notes.txt" in os.listdir(tmp_path / "show") and len(os.listdir(tmp_path / "show")) == 6
    assert not _leftovers(tmp_path)
    write_sequence(png_frames[:2], tmp_path, seq)
    assert sorted(os.listdir(tmp_path / "show")) == ["show_00000.png", "show_00001.png"]
    assert not _leftovers(tmp_path)


def test_verification_catches_missing_changed_and_extra_files(png_frames, tmp_path):
    seq = SequenceDeliverable(name="v")
    folder = write_sequence(png_frames[:4], tmp_path, seq).folder
    assert verify_sequence(folder, png_frames[:4], seq) == []
    os.remove(os.path.join(folder, "v_00003.png"))
    img = _pixels(os.path.join(folder, "v_00001.png")).copy()
    img[5, 5] ^= 1
    oiio.ImageBuf(img).write(os.path.join(folder, "v_00001.png"))
    open(os.path.join(folder, "stray.png"), "wb").close()
    problems = verify_sequence(folder, png_frames[:4], seq)
    assert any("1 of 4 files missing (first: v_00003.png)" in p for p in problems)
    assert any("v_00001.png differs from its source frame" in p for p in problems)
    assert any("stray.png" in p for p in problems)
    assert any("v_00000.png is 64×64×3 uint8, expected 64×64×3 uint16" in p
               for p in verify_sequence(folder, png_frames[:4], SequenceDeliverable(name="v", bits=16)))


def test_non_square_frames_are_not_dome_masters(tmp_path, wide_frames):
    with pytest.raises(DeliveryInputError, match="not square"):
        write_sequence(wide_frames[:1], tmp_path, SequenceDeliverable(name="w", size=1024))
    assert not os.path.exists(tmp_path / "w") and not _leftovers(tmp_path)
    assert picture(wide_frames[0], transfer="srgb", bits=8).shape == (128, 256, 3)


def test_sources_inside_the_show_folder_are_refused(png_frames, tmp_path):
    seq = SequenceDeliverable(name="s")
    files = write_sequence(png_frames[:2], tmp_path, seq).files
    with pytest.raises(DeliveryInputError, match="inside the show folder"):
        write_sequence(list(files), tmp_path, seq)
    assert all(os.path.exists(f) for f in files)
