"""The harmonic series of the row sequence against the exact antiderivative window means."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.sweep.tone_model import (
    harmonic_coefficients,
    harmonic_count,
    sampled_row_means,
    truncation_bound,
)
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
