"""Frequency limits, channel spacing, capacity and exposure nulls (thesis §3.2, §3.4)."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect.limits import exposure_gain, limits
from vlcsim.detect.synthetic import row_means
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Sine


def test_iphone6_at_1_1000_s():
    cam = get_preset("iphone6")
    lim = limits(cam, exposure_s=1e-3, window="hann")
    tau = 12.65e-6
    assert lim.nyquist_hz == pytest.approx(1 / (2 * tau))
    assert lim.spacing_hz == pytest.approx(4 / (2448 * tau))  # Hann: 4 bins
    assert (lim.f_min_hz, lim.f_min_by) == (200.0, "flicker")
    assert lim.f_max_by == "exposure" and lim.f_max_hz == pytest.approx(10 / (np.pi * 1e-3))
    np.testing.assert_allclose(lim.null_frequencies_hz[:3], [1000.0, 2000.0, 3000.0])
    ch = np.asarray(lim.channels_hz)
    assert lim.capacity == ch.size > 0
    assert np.all(np.diff(ch) >= lim.spacing_hz * (1 - 1e-9))
    assert ch.min() >= lim.f_min_hz and ch.max() <= lim.f_max_hz
    assert np.all(exposure_gain(ch, 1e-3) >= 0.1)  # none near a null
    assert not np.any(np.abs(ch - 1000.0) < 50.0)


def test_spacing_and_capacity_follow_the_window_and_profile_length():
    cam = get_preset("lumia1020")
    caps = [limits(cam, window=w, samples=1000).capacity for w in ("rect", "hann", "blackman")]
    assert caps[0] > caps[1] > caps[2]
    short, long = limits(cam, samples=100), limits(cam, samples=1000)
    assert short.spacing_hz == pytest.approx(10 * long.spacing_hz)
    lum = limits(cam)
    assert lum.f_max_by == "nyquist"  # 60 µs exposure: the exposure limit is above Nyquist


def test_exposure_gain_matches_row_means_of_a_sine():
    cam = get_preset("generic640")
    exposure = 1.3e-3
    t = cam.rolling_shutter(exposure_s=exposure).row_start_s() + exposure / 2  # window centres
    for f in (300.0, 769.2307692, 1100.0, 2400.0):
        m = row_means(Sine(f, depth=1.0), cam, exposure_s=exposure)
        # The row means are ½ + ½·sinc(f·τ_exp)·sin(2πf·t_mid): least squares on [1, sin, cos]
        # at the window centres recovers the amplitude exactly.
        basis = np.c_[np.ones_like(t), np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)]
        coef = np.linalg.lstsq(basis, m, rcond=None)[0]
        assert np.hypot(coef[1], coef[2]) == pytest.approx(0.5 * exposure_gain(f, exposure),
                                                           abs=1e-9)
    assert exposure_gain(1 / exposure, exposure) == pytest.approx(0.0, abs=1e-12)
    assert exposure_gain(0.5 / exposure, exposure) == pytest.approx(2 / np.pi)


def test_flicker_limit_and_row_nyquist_come_from_one_place():
    from vlcsim.detect import FLICKER_HZ as detect_flicker
    from vlcsim.detect.limits import FLICKER_HZ

    assert detect_flicker is FLICKER_HZ
    cam = get_preset("lumia1020")
    assert limits(cam).nyquist_hz == cam.rolling_shutter().nyquist_hz
    assert limits(cam, samples=4352).f_min_hz == max(FLICKER_HZ, 1 / cam.frame_period_s)


def test_bad_arguments():
    cam = get_preset("iphone6")
    with pytest.raises(ParameterError, match="window"):
        limits(cam, window="flat")
    with pytest.raises(ParameterError, match="samples"):
        limits(cam, samples=1)
    with pytest.raises(ParameterError, match="samples"):
        limits(cam, samples=3)  # the main lobe alone is wider than the band
