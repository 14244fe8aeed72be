"""Thermal and droplet erosion: mass bookkeeping, determinism, and what each must do to a slope."""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from terrain import Heightfield, TerrainError
from terrain.erosion import (ErosionError, HydraulicErosion, ThermalErosion, hydraulic_erosion,
                             thermal_erosion)


def hills(n=96, m=80, seed=0):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:m, 0:n].astype(float)
    return (np.sin(x / 9) * np.cos(y / 7) * 120 + 200 + rng.random((m, n)) * 10).astype(np.float32)



def test_thermal_conserves_volume_and_relaxes_to_the_talus_angle():
    h = np.zeros((40, 50), np.float64)
    h[15:25, 20:30] = 400.0  # a block with vertical walls
    out, rep = thermal_erosion(h, iterations=400, talus_angle=30.0, rate=0.5, spacing=10.0)
    assert rep.outflow == 0.0 and abs(rep.relative_drift) < 1e-12
    assert rep.volume_before == pytest.approx(400.0 * 100 * 100)
    assert out.sum() == pytest.approx(h.sum(), rel=1e-12)
    # every neighbour pair ends at most (nearly) at the angle of repose
    diff = np.abs(np.diff(out, axis=1)) / 10.0
    assert np.degrees(np.arctan(diff.max())) < 32.0
    assert out.max() < 400.0 and out.min() >= 0.0


def test_thermal_leaves_gentle_slopes_alone():
    y, x = np.mgrid[0:30, 0:30].astype(float)
    h = x * 10.0 * math.tan(math.radians(20))  # a 20° ramp with 10 m spacing
    out, rep = thermal_erosion(h, iterations=20, talus_angle=30.0, spacing=10.0)
    np.testing.assert_array_equal(out, h)


def test_hydraulic_is_seeded_bookkept_and_erodes():
    h = hills()
    a, ra = hydraulic_erosion(h, droplets=4000, seed=7, spacing=30.0)
    b, rb = hydraulic_erosion(h, droplets=4000, seed=7, spacing=30.0)
    c, _ = hydraulic_erosion(h, droplets=4000, seed=8, spacing=30.0)
    np.testing.assert_array_equal(a, b)
    assert ra == rb
    assert not np.array_equal(a, c)
    assert a.dtype == np.float32 and not np.array_equal(a, h)
    # mass: what left the terrain went off the edges, the rest is float32 rounding
    assert ra.outflow >= 0.0
    assert abs(ra.relative_drift) < 1e-6
    assert ra.volume_after + ra.outflow - ra.drift == pytest.approx(ra.volume_before, rel=1e-12)
    # water moves material downhill: the terrain's potential energy (Σ h²/2 over the base) drops
    base = float(h.min())
    assert (((a - base).astype(float)) ** 2).sum() < (((h - base).astype(float)) ** 2).sum()
    # and hollows fill: the lowest tenth of the cells rises on average
    low = h < np.percentile(h, 10)
    assert a[low].mean() > h[low].mean()


def test_hydraulic_on_a_bowl_loses_nothing():
    y, x = np.mgrid[0:64, 0:64].astype(float)
    h = ((x - 31.5) ** 2 + (y - 31.5) ** 2) * 0.5  # every drop runs to the middle
    out, rep = hydraulic_erosion(h, droplets=3000, seed=1, spacing=5.0, max_steps=200)
    assert rep.outflow == 0.0
    assert abs(rep.drift) / rep.volume_before < 1e-12  # float64 input: only float64 rounding
    assert out[28:36, 28:36].mean() > h[28:36, 28:36].mean()  # sediment collects in the bottom


def test_spec_sections_apply_to_heightfields_and_record_the_report():
    hf = Heightfield(hills(), spacing=30.0, origin=(5.0, 6.0))
    out = HydraulicErosion(droplets=500, seed=3).apply(ThermalErosion(iterations=5).apply(hf))
    assert isinstance(out, Heightfield) and out.spacing == 30.0 and out.origin == (5.0, 6.0)
    methods = [r["method"] for r in out.metadata["erosion"]]
    assert methods == ["thermal", "hydraulic"]
    assert all(abs(r["relative_drift"]) < 1e-6 for r in out.metadata["erosion"])
    assert "erosion" not in hf.metadata
    assert ThermalErosion(talus_angle=95).validate() == [("talus_angle", "expected a value in [0, 90), got 95")]
    assert HydraulicErosion(inertia=1.0).validate()[0][0] == "inertia"
    assert HydraulicErosion().validate() == []


def test_bad_parameters_raise_erosion_errors_that_pickle():
    with pytest.raises(ErosionError, match="rate") as err:
        thermal_erosion(np.zeros((4, 4)), rate=0.0)
    assert isinstance(err.value, TerrainError)
    again = pickle.loads(pickle.dumps(err.value))
    assert again.parameter == "rate" and str(again) == str(err.value)
    with pytest.raises(ErosionError, match="heights"):
        hydraulic_erosion(np.zeros(5))
    with pytest.raises(ErosionError, match="droplets"):
        hydraulic_erosion(np.zeros((4, 4)), droplets=-1)


def test_thermal_parallel_and_serial_kernels_agree_exactly():
    from terrain import erosion

    rng = np.random.default_rng(9)
    h = rng.random((520, 510)) * 200.0
    assert h.size >= erosion._PARALLEL_CELLS  # the public call takes the threaded path
    out, rep = thermal_erosion(h, iterations=3, talus_angle=20.0, spacing=10.0)
    talus = math.tan(math.radians(20.0)) * 10.0
    serial = erosion._thermal_serial(h.copy(), np.empty_like(h), np.empty(h.shape + (8,)), talus, 0.5, 3)
    np.testing.assert_array_equal(out, serial)
    assert abs(rep.relative_drift) < 1e-12
