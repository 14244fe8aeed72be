"""delivery.qc against constructed truth: statistics typed in by hand, a sequence with one black, one NaN,
one flickering frame and a seam injected at one known cube-face boundary, built through the real assembly."""
from __future__ import annotations

import json

import numpy as np
import pytest

from delivery.errors import DeliverySpecError
from delivery.qc import (
    QcSettings, flicker_departures, frame_problems, frame_stats, inside_mask, layout_assembly, seam_ratios,
    sequence_checks, write_qc_report,
)
from projections import cube_to_fisheye, cube_to_equirect
from projections.imageio import write_frame

# -- frame_stats --------------------------------------------------------------------------------------------


def test_frame_stats_against_hand_computed_values():
    px = np.zeros((2, 3, 3), np.float32)
    px[0, 0] = (0.9, 0.0, 0.0)  # luminance 0.9 * 0.2126
    px[0, 1] = (0.0, 1.0, 0.0)  # 0.7152, clipped (G >= 1)
    px[0, 2] = (0.0, 0.0, 2.0)  # 0.1444, clipped
    px[1, 0] = (np.nan, 0.5, 0.5)
    px[1, 1] = (np.inf, 0.0, 0.0)
    px[1, 2] = (0.0, 0.0, 0.0)  # black
    s = frame_stats(px)
    lum = np.array([0.9 * 0.2126, 0.7152, 2 * 0.0722, 0.0])
    assert s["pixels"] == 4 and s["nan"] == 1 and s["inf"] == 1
    assert s["mean_luminance"] == pytest.approx(lum.mean(), rel=1e-6)
    assert s["std_luminance"] == pytest.approx(lum.std(), rel=1e-5)
    assert s["min"] == 0.0 and s["max"] == 2.0
    assert s["black_share"] == pytest.approx(0.25) and s["clipped_share"] == pytest.approx(0.5)
    json.dumps(s, allow_nan=False)  # small and JSON-able


def test_frame_stats_mask_grey_and_empty():
    px = np.full((4, 4), 0.25, np.float32)
    px[0, 0] = 100.0
    mask = np.ones((4, 4), bool)
    mask[0, 0] = False
    s = frame_stats(px, mask=mask)
    assert s["pixels"] == 15 and s["max"] == 0.25 and s["mean_luminance"] == pytest.approx(0.25)
    empty = frame_stats(np.full((3, 3, 3), np.nan, np.float32))
    assert empty["mean_luminance"] is None and empty["nan"] == 9
    assert frame_problems(empty, QcSettings())[0].startswith("nonfinite: 9 NaN")


def test_frame_problems_thresholds():
    qc = QcSettings()
    rng = np.random.default_rng(1)
    good = rng.uniform(0.1, 0.6, (32, 32, 3)).astype(np.float32)
    assert frame_problems(frame_stats(good), qc) == []
    flat = np.full((32, 32, 3), 0.4, np.float32)
    assert [p.split(":")[0] for p in frame_problems(frame_stats(flat), qc)] == ["blank"]
    hot = good.copy()
    hot[:20] = 1.5
    assert [p.split(":")[0] for p in frame_problems(frame_stats(hot), qc)] == ["clipped"]
    nan = good.copy()
    nan[3, 4, 1] = np.nan
    assert [p.split(":")[0] for p in frame_problems(frame_stats(nan), qc)] == ["nonfinite"]
    assert frame_problems(frame_stats(nan), QcSettings(nonfinite=1)) == []


def test_settings_validate_and_coerce():
    assert QcSettings().validate() == []
    assert [f for f, _ in QcSettings(black_share=2, flicker_window=0, seam_ratio=0.5).validate()] == \
        ["black_share", "flicker_window", "seam_ratio"]
    assert QcSettings.coerce({"flicker": 0.1}).flicker == 0.1
    with pytest.raises(DeliverySpecError, match="qc.flickr: unknown QC setting"):
        QcSettings.coerce({"flickr": 0.1})
    with pytest.raises(DeliverySpecError, match="qc.black_share"):
        QcSettings.coerce({"black_share": 5})


# -- flicker ------------------------------------------------------------------------------------------------


def test_flicker_trend_ignores_one_bad_neighbour():
    means = [0.2 + 0.01 * i for i in range(20)]
    means[7] *= 1.3
    dep = flicker_departures(means, 3)
    assert dep[7] == pytest.approx(0.3, rel=1e-9)  # the trend through a straight line is the line itself
    assert max(d for i, d in enumerate(dep) if i != 7) < 1e-9
    means[12] = None
    assert flicker_departures(means, 3)[12] is None


# -- a synthetic dome sequence --------------------------------------------------------------------------------
N, S = 96, 192  # face and dome master sizes


def _face_dirs(face: str, n: int) -> np.ndarray:
    """docs/conventions.md: pixel (i, j) centre a = 2(j+0.5)/N - 1, b = 1 - 2(i+0.5)/N, the face table."""
    j, i = np.meshgrid(np.arange(n), np.arange(n))
    a = 2 * (j + 0.5) / n - 1
    b = 1 - 2 * (i + 0.5) / n
    one = np.ones_like(a)
    d = {"f": (a, b, one), "r": (one, b, -a), "b": (-a, b, -one), "l": (-one, b, a),
         "t": (a, one, -b), "d": (a, -one, b)}[face]
    v = np.stack(d, axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True), a, b


def _scene(face: str, n: int, gain: float = 1.0, seam: float = 0.0) -> np.ndarray:
    """A smooth sky of the direction; ``seam`` adds a step on face r that is full at its edge with f
    (a = -1) and fades to nothing at its other edges (a = +1, b = +1 toward t, b = -1 toward d)."""
    v, a, b = _face_dirs(face, n)
    lum = 0.25 + 0.08 * v[..., 0] + 0.1 * v[..., 1] + 0.05 * v[..., 2] + 0.03 * v[..., 0] * v[..., 2]
    if seam and face == "r":
        lum = lum + seam * np.clip(-a, 0, 1) * (1 - np.abs(b))
    rgb = lum[..., None] * np.array([1.0, 0.95, 0.85])
    return (gain * rgb).astype(np.float32)


def _dome(gain=1.0, seam=0.0, tilt=0.0) -> np.ndarray:
    faces = {f: _scene(f, N, gain, seam) for f in "frbltd"}
    return cube_to_fisheye(faces, S, 180.0, tilt, alpha=None)


BLACK, NAN, FLICKER, SEAM = 4, 9, 14, 19


def _sequence(tmp_path, tilt=0.0, count=24):
    paths = []
    for k in range(count):
        gain = 1.0 + 0.01 * k  # a slow brightening: the trend
        img = _dome(gain * (1.25 if k == FLICKER else 1.0), seam=0.04 if k == SEAM else 0.0, tilt=tilt)
        if k == BLACK:
            img[:] = 0.0
        if k == NAN:
            img[S // 2, S // 3] = np.nan
            img[S // 3, S // 2, 1] = np.inf
        path = str(tmp_path / f"dome.{k:04d}.exr")
        alpha = inside_truth(S)[..., None].astype(np.float32)
        write_frame(path, {"rgb": img, "alpha": alpha}, ("rgb", "alpha"),
                    {"tgs:assembly": "fisheye", "tgs:aperture": 180.0, "tgs:tilt": float(tilt)}, premultiplied=True)
        paths.append(path)
    return paths


def inside_truth(s: int) -> np.ndarray:
    j, i = np.meshgrid(np.arange(s), np.arange(s))
    x, y = 2 * (j + 0.5) / s - 1, 1 - 2 * (i + 0.5) / s
    return x * x + y * y <= 1.0


def test_inside_mask_is_the_circle():
    a = layout_assembly({"kind": "fisheye", "aperture": 180, "tilt": 30}, (S, S))
    assert np.array_equal(inside_mask(a, (S, S)), inside_truth(S))


def test_synthetic_sequence_is_flagged_exactly_there(tmp_path):
    paths = _sequence(tmp_path)
    report = sequence_checks(paths, None, QcSettings(), "fisheye", frames=range(100, 124))
    flagged = {c.name: [f.frame for f in c.flagged] for c in report.checks}
    assert flagged == {"black": [100 + BLACK], "blank": [], "nonfinite": [100 + NAN], "clipped": [],
                       "flicker": [100 + FLICKER], "seams": [100 + SEAM]}, report.summary()
    seam = report.check("seams")
    assert [f.note for f in seam.flagged] == ["f|r"]
    assert report.check("flicker").value == pytest.approx(0.25, rel=0.02)
    assert report.check("nonfinite").value == 2
    # everywhere else the seam ratio is near 1: a smooth image changes evenly across a boundary
    clean = [e["seams"] for e in report.frames if e["frame"] not in (100 + SEAM, 100 + BLACK)]
    assert max(max(r.values()) for r in clean) < 1.6
    assert not report.passed
    out = tmp_path / "qc" / "report.json"
    write_qc_report(report, str(out))
    data = json.loads(out.read_text())
    assert data["passed"] is False and {c["name"]: c["value"] is not None for c in data["checks"]}["seams"]


def test_seam_is_located_with_the_tilt(tmp_path):
    """With tilt 60 the f|r boundary is elsewhere in the image; the geometry from the frame's metadata finds it."""
    img = _dome(seam=0.04, tilt=60.0)
    right = seam_ratios(img, layout_assembly({"kind": "fisheye", "aperture": 180, "tilt": 60}, img.shape[:2]))
    wrong = seam_ratios(img, layout_assembly({"kind": "fisheye", "aperture": 180, "tilt": 0}, img.shape[:2]))
    assert max(right, key=right.get) == "f|r" and right["f|r"] > 5
    assert max(wrong.values()) < right["f|r"] / 2


def test_equirect_seam():
    faces = {f: _scene(f, 64, seam=0.05) for f in "frbltd"}
    pano = cube_to_equirect(faces, 256)
    r = seam_ratios(pano, layout_assembly("equirect", pano.shape[:2]))
    assert max(r, key=r.get) == "f|r" and r["f|r"] > 5
    clean = seam_ratios(cube_to_equirect({f: _scene(f, 64) for f in "frbltd"}, 256),
                        layout_assembly("equirect", pano.shape[:2]))
    assert max(clean.values()) < 1.6


def test_png_dome_without_tilt_skips_seams(tmp_path):
    paths = []
    for k in range(5):
        p = str(tmp_path / f"d.{k}.png")
        write_frame(p, {"rgb": _dome(1 + 0.01 * k)}, ("rgb",), {"tgs:assembly": "fisheye"})
        paths.append(p)
    report = sequence_checks(paths, None, QcSettings(), "fisheye")
    assert "tilt and aperture" in report.check("seams").skipped and report.passed
    report = sequence_checks(paths, None, QcSettings(), {"kind": "fisheye", "tilt": 0, "aperture": 180})
    assert report.check("seams").value < 1.6 and report.passed


def test_unknown_layout_is_a_spec_error():
    with pytest.raises(DeliverySpecError, match="unknown layout 'fishey'"):
        layout_assembly("fishey", (8, 8))


def test_stats_cost_on_a_4k_frame():
    """The statistics of a 4096² RGB frame take well under a second (the benchmark measures it properly)."""
    import time

    px = np.random.default_rng(0).random((4096, 4096, 3), dtype=np.float32)
    frame_stats(px[:8, :8])  # compile
    t = time.perf_counter()
    s = frame_stats(px)
    assert time.perf_counter() - t < 1.0 and s["pixels"] == 4096 * 4096
    assert s["mean_luminance"] == pytest.approx(0.5, abs=1e-3)
