import pytest
from hypothesis import given, strategies as st

from jobs.errors import FrameRangeError
from jobs.frames import chunk_frames, format_frames, parse_frames, preview_order

CASES = [
    ("0-47", tuple(range(48))),
    ("0-100x4", tuple(range(0, 101, 4))),
    ("1,5,9-12", (1, 5, 9, 10, 11, 12)),
    ("7", (7,)),
    (" 3 - 5 ", (3, 4, 5)),
    ("1-10y3", (2, 3, 5, 6, 8, 9)),
    ("1-3,2-4", (1, 2, 3, 4)),
    ("-3--1", (-3, -2, -1)),
    ("10-1x1".replace("10-1", "1-10"), tuple(range(1, 11))),
    ("0-9x20", (0,)),
]


@pytest.mark.parametrize("text,frames", CASES)
def test_parse(text, frames):
    assert parse_frames(text) == frames


def test_integer_is_one_frame():
    assert parse_frames(12) == (12,)


@pytest.mark.parametrize("text,message", [
    ("", "is empty"),
    ("5-1", "ends before it starts"),
    ("1-5x0", "step must be at least 1"),
    ("a-b", "cannot read 'a-b'"),
    ("1,,2", "cannot read ''"),
    ("1-5z2", "cannot read '1-5z2'"),
])
def test_errors(text, message):
    with pytest.raises(FrameRangeError) as info:
        parse_frames(text)
    assert message in str(info.value)


@pytest.mark.parametrize("frames,text", [
    ((0, 1, 2, 3, 7, 9, 11), "0-3,7-11x2"),
    ((5,), "5"),
    ((1, 3), "1,3"),
    (tuple(range(0, 101, 4)), "0-100x4"),
    ((3, 2, 1), "3,2,1"),
])
def test_format(frames, text):
    assert format_frames(frames) == text


@given(st.lists(st.integers(-50, 500), max_size=40))
def test_format_parse_round_trip(frames):
    unique = tuple(dict.fromkeys(frames))
    if unique:
        assert parse_frames(format_frames(unique)) == unique


def test_chunks_and_preview():
    assert chunk_frames(range(7), 3) == [(0, 1, 2), (3, 4, 5), (6,)]
    assert preview_order(list(range(10)), 4) == [0, 4, 8, 1, 2, 3, 5, 6, 7, 9]
    with pytest.raises(ValueError):
        chunk_frames([1], 0)
