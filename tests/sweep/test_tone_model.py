"""The harmonic series of the row sequence against the exact antiderivative window means."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.render.binning import binned_means
from vlcsim.sweep.metrics import tone_depth
from vlcsim.sweep.tone_model import (
    HarmonicSeries,
    actual_frequency_hz,
    harmonic_coefficients,
    harmonic_count,
    sampled_row_means,
    truncation_bound,
)
from vlcsim.timing import RollingShutter
from vlcsim.waveforms import Sine, Square

ROW_S = 1 / 30 / 60  # 60 rows per 1/30 s


@pytest.mark.slow
@pytest.mark.parametrize("nu", [0.25, 1 / 3, 0.2, 0.4, 0.1234567])
@pytest.mark.parametrize("exposure_rows", [0.3, 1.0, 2.2])
@pytest.mark.parametrize("waveform", [
    {"duty": 0.5}, {"duty": 0.3, "phase_rad": 1.1},
    {"duty": 0.6, "phase_rad": -0.4, "rise_s": 2e-5, "fall_s": 5e-5},
])
def test_series_equals_exact_window_means(nu, exposure_rows, waveform):
    """M(r) from the harmonics = Waveform.mean (antiderivative) within the stated bound, also for
    τ_exp < τ_row where the odd harmonics alias onto the fundamental (ν = 1/4, 1/3: exactly)."""
    f = nu / ROW_S
    w = Square(f, **waveform)
    tau = exposure_rows * ROW_S
    t = 3.7e-3 + np.arange(60) * ROW_S
    exact = w.mean(t, t + tau)
    series = sampled_row_means(w, t, tau)
    bound = truncation_bound(f, tau, harmonic_count(f, tau))
    assert bound <= 1e-4
    error = np.abs(series - exact).max()
    assert error <= bound
    # With the fundamental alone (the continuous-time model) the rows are far off.
    fundamental = sampled_row_means(w, t, tau, harmonics=1)
    assert np.abs(fundamental - exact).max() > max(100 * error, 1e-3)


def test_coefficients_of_a_square_wave():
    """|C_n| = sin(πnD)/(πn) for a sharp square wave; the series of a sine has one term."""
    n = np.arange(1, 8)
    c = harmonic_coefficients(Square(100.0, duty=0.3), n)
    np.testing.assert_allclose(np.abs(c), np.abs(np.sin(np.pi * n * 0.3)) / (np.pi * n),
                               rtol=1e-12, atol=1e-15)
    s = Sine(100.0, phase_rad=0.3, depth=0.8)
    t = np.arange(40) * 1e-4
    np.testing.assert_allclose(sampled_row_means(s, t, 3e-4), s.mean(t, t + 3e-4), atol=1e-12)


# The 4 kHz LED of the bundled luxapose_rig scene on the native lumia1020 (4352 rows, τ_row =
# 1/47.54 kHz), exposed for two row times (vlcsim.report.twin.EXPOSURE_S).
LUMIA_ROW_S = 1 / 47.54e3
LUMIA = RollingShutter(rows=4352, columns=1, row_time_s=LUMIA_ROW_S, exposure_s=2 * LUMIA_ROW_S)
# A second camera: 600 rows of 1/18 ms, binned 2 sub-rows to a row, 0.3 ms exposure.
SMALL = RollingShutter(rows=300, columns=1, row_time_s=1 / 9000, exposure_s=3e-4, t0_s=1.3e-3)


def _depth(means, waveform, timing, bins=1.0):
    """Tone depth of ``means`` at the channel frequency, as ``contrast_model`` measures it."""
    return tone_depth(binned_means(means, timing, bins)[:, None],
                      frequency_hz=waveform.frequency_hz, row_time_s=timing.row_time_s)


def _depths(waveform, timing, bins=1.0):
    """(model, exact) tone depth: the harmonic series' and the waveform's own window means."""
    return (_depth(HarmonicSeries(waveform), waveform, timing, bins),
            _depth(waveform, waveform, timing, bins))


@pytest.mark.parametrize("timing, bins, waveform", [
    (LUMIA, 1.0, Square(4000.0, jitter_s=12e-6, jitter_seed=5)),
    (LUMIA, 1.0, Square(4000.0, rise_tau_s=20e-6, fall_tau_s=20e-6)),
    (SMALL, 2.0, Square(2500.0, duty=0.3, phase_rad=0.7, jitter_s=8e-6, jitter_seed=3,
                        rise_tau_s=15e-6, fall_tau_s=40e-6, slow_fraction=0.6)),
    (SMALL, 2.0, Square(1500.0, duty=0.6, rise_tau_s=30e-6)),
])
def test_jitter_and_first_order_edges_use_the_exact_window_means(timing, bins, waveform):
    """Jittered (one seeded table of edges, as rendered) and RC-edged tags: the model is the
    waveform's exact window means, so its tone depth equals the exact one (the plain trapezoid
    series gave 1.215 for the Lumia RC case against 1.085)."""
    model, exact = _depths(waveform, timing, bins)
    np.testing.assert_allclose(model, exact, rtol=1e-9)
    plain = Square(waveform.frequency_hz, duty=waveform.duty, phase_rad=waveform.phase_rad)
    plain = _depth(plain, plain, timing, bins)
    assert abs(plain - exact) > 0.01 * exact  # the features matter at these settings
    with pytest.raises(TypeError, match="jitter or first-order"):
        harmonic_coefficients(waveform, np.arange(1, 4))


@pytest.mark.parametrize("timing, bins, waveform, expected", [
    pytest.param(LUMIA, 1.0, Square(4000.0, frequency_error=0.005), 0.0455,
                 marks=pytest.mark.slow),
    (SMALL, 2.0, Square(1000.0, duty=0.4, phase_rad=-0.3, rise_s=3e-5, fall_s=5e-5,
                        frequency_error=-0.02), None),
])
def test_frequency_offset_moves_the_tone_off_the_candidate(timing, bins, waveform, expected):
    """The series runs at f·(1 + frequency_error) and the metric looks at the channel f: the tone
    depth equals the exact one at 1e-3 (0.5 % on the Lumia's 4352 rows: 0.045, not 1.215; −2 % on
    300 rows: 0.64 of a cycle off over the profile)."""
    model, exact = _depths(waveform, timing, bins)
    np.testing.assert_allclose(model, exact, rtol=1e-3)
    if expected is not None:
        assert model == pytest.approx(expected, abs=5e-4)
    assert actual_frequency_hz(waveform) == pytest.approx(
        waveform.frequency_hz * (1 + waveform.frequency_error), rel=1e-15)
