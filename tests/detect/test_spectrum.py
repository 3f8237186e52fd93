"""Closed-form checks of the Goertzel DTFT, the windows (Table 3.1) and the SNR (Eq. 3.6)."""

import numpy as np
import pytest

from vlcsim.detect.spectrum import (
    WINDOWS,
    analyze,
    find_peak,
    get_window,
    goertzel,
    nearest_bin,
    noise_power,
    prepare,
    refine_peak,
)
from vlcsim.errors import ParameterError


def test_goertzel_equals_the_dtft_sum():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3, 257))
    nu = np.array([0.0, 0.01234, 0.25, 0.4999])
    direct = x @ np.exp(-2j * np.pi * np.outer(np.arange(257), nu))
    np.testing.assert_allclose(goertzel(x, nu), direct, rtol=1e-10, atol=1e-9)


def test_pure_tone_magnitude_is_amplitude_times_window_sum():
    n, nu, amp = 500, 0.1234, 0.7  # ν·N = 61.7: between bins
    t = np.arange(n)
    for name in WINDOWS:
        w = get_window(name, n)
        # A complex exponential: |X(ν)| = A·Σw exactly.
        x = amp * np.exp(2j * np.pi * nu * t) * w
        direct = np.sum(x * np.exp(-2j * np.pi * nu * t))
        np.testing.assert_allclose(abs(direct), amp * w.sum(), rtol=1e-12)
        # A real cosine: A/2·Σw plus a small image term from −ν.
        got = abs(goertzel(amp * np.cos(2 * np.pi * nu * t + 0.4) * w, nu))
        assert got == pytest.approx(amp / 2 * w.sum(), rel=5e-3)


def test_dtft_recovers_the_scalloping_loss_of_the_nearest_fft_bin():
    n = 400
    nu = (100 + 0.5) / n  # half a bin off the grid: the worst case for the FFT
    x = np.cos(2 * np.pi * nu * np.arange(n))
    dtft = abs(goertzel(x, nu))
    fft = abs(nearest_bin(x, nu))
    assert dtft == pytest.approx(n / 2, rel=1e-2)
    # Rectangular window at half a bin: |sin(π/2)/(N·sin(π/2N))| → 2/π (−3.92 dB).
    assert 20 * np.log10(fft / dtft) == pytest.approx(20 * np.log10(2 / np.pi), abs=0.05)


# Measured values for scipy's windows (Harris 1978); Table 3.1 lists −61.5 dB for Blackman.
SIDE_LOBES_DB = {"rect": -13.26, "hann": -31.47, "hamming": -42.68, "blackman": -58.11}


@pytest.mark.parametrize("name", sorted(WINDOWS))
def test_main_lobe_width_half_power_width_and_side_lobes_match_table_3_1(name):
    n = 64
    spec = WINDOWS[name]
    w = get_window(name, n)
    bins = np.linspace(0, 8, 8001)  # in FFT bins (1 bin = 1/N cycles per sample)
    mag = np.abs(goertzel(w, bins / n))
    db = 20 * np.log10(np.maximum(mag / mag[0], 1e-12))
    first_null = bins[np.argmax(np.diff(db) > 0)]  # where |W| turns up again
    assert 2 * first_null == pytest.approx(spec.main_lobe_bins, abs=0.01)
    half_power = 2 * bins[np.argmax(db < -3.0103)]
    assert half_power == pytest.approx(spec.half_power_bins, abs=0.02)
    side = db[bins > first_null].max()
    assert side == pytest.approx(SIDE_LOBES_DB[name], abs=0.3)  # large-N values; N = 64 here
    if name != "blackman":
        assert side <= spec.side_lobe_db + 0.5


@pytest.mark.parametrize(("name", "nu"), [("rect", 32 / 256), ("hann", 0.1234),
                                          ("hamming", 0.1234), ("blackman", 0.1234)])
def test_snr_of_a_known_tone_in_known_noise_matches_eq_3_6(name, nu):
    # Off the FFT grid the rectangular window's −13 dB side lobes leak the tone into the bins the
    # noise is estimated from (the reason for windows), so its tone sits on a bin.
    rng = np.random.default_rng(7)
    n, amp, sigma = 256, 1.0, 0.5
    w = get_window(name, n)
    expected = 10 * np.log10((amp / 2 * w.sum()) ** 2 / (sigma ** 2 * np.sum(w ** 2)))
    t = np.arange(n)
    snr = [analyze(amp * np.cos(2 * np.pi * nu * t + rng.uniform(0, 6)) + rng.normal(0, sigma, n),
                   row_time_s=1.0, candidates_hz=[nu], window=name).snr_db[0]
           for _ in range(300)]
    assert np.mean(snr) == pytest.approx(expected, abs=0.5)


def test_noise_power_estimate_is_sigma_squared_times_window_energy():
    rng = np.random.default_rng(3)
    n, sigma = 512, 0.3
    w = get_window("hann", n)
    est = [noise_power(prepare(rng.normal(0, sigma, n), window="hann"), window="hann")
           for _ in range(200)]
    assert np.mean(est) == pytest.approx(sigma ** 2 * np.sum(w ** 2), rel=0.05)


def test_pure_noise_stays_below_the_14_db_decision():
    rng = np.random.default_rng(11)
    snr = np.array([analyze(rng.normal(size=300), row_time_s=1.0,
                            candidates_hz=[0.05, 0.1, 0.2, 0.3]).snr_db for _ in range(300)])
    assert snr.max() < 14.0
    assert np.median(snr) == pytest.approx(10 * np.log10(np.log(2)), abs=1.0)


def test_peak_refined_between_bins():
    rng = np.random.default_rng(5)
    n, nu = 300, 0.08765
    x = np.cos(2 * np.pi * nu * np.arange(n) + 1.0) + rng.normal(0, 0.05, n)
    xw = prepare(x, window="hann")
    assert refine_peak(xw, cycles_per_row=0.0877, half_width_cycles=2 / n) == \
        pytest.approx(nu, abs=0.01 / n)
    assert find_peak(xw, band_cycles=(0.01, 0.5), window="hann") == pytest.approx(nu, abs=0.01 / n)


def test_bad_inputs_raise_parameter_errors():
    x = np.zeros(64)
    with pytest.raises(ParameterError, match="candidates_hz"):
        analyze(x, row_time_s=1e-4, candidates_hz=[6000.0])  # above the 5 kHz row Nyquist
    with pytest.raises(ParameterError, match="window"):
        analyze(x, row_time_s=1e-4, candidates_hz=[100.0], window="kaiser")
    with pytest.raises(ParameterError, match="method"):
        analyze(x, row_time_s=1e-4, candidates_hz=[100.0], method="music")
    with pytest.raises(ParameterError, match="profile"):
        analyze(np.zeros(4), row_time_s=1e-4, candidates_hz=[100.0])
