"""The CFAR tone test (vlcsim.detect.tone) and the detector's ``cfar`` rule (issue 20)."""

import numpy as np
import pytest
import scipy.stats

from vlcsim.camera import get_preset
from vlcsim.detect import detect
from vlcsim.detect.spectrum import analyze
from vlcsim.detect.synthetic import row_means
from vlcsim.detect.tone import (
    ToneModel,
    candidate_level,
    fit_frequency,
    frequency_crb,
    nuisance,
    strip_noise,
    threshold_statistic,
    tone_test,
)
from vlcsim.errors import ParameterError
from vlcsim.score import wilson
from vlcsim.waveforms import Constant, Square


def wilson_interval(k, n):
    w = wilson(k, n)
    return w["low"], w["high"]

CAM = get_preset("iphone6").scaled(320, 240)
TAU = CAM.row_time_s
WIDTH = 60  # px across the readout axis


def _patch_frame(rows_signal, *, width=WIDTH, level=0.6, sigma=0.0, seed=0, texture=None):
    """A frame with one flat bright patch whose rows carry ``rows_signal`` (len = patch rows)."""
    rng = np.random.default_rng(seed)
    frame = np.full((CAM.height, CAM.width), 0.05)
    rows = len(rows_signal)
    y0, x0 = 100 - rows // 2, 130
    patch = level * np.asarray(rows_signal)[:, None] * np.ones((1, width))
    if texture is not None:
        patch = patch * texture
    frame[y0:y0 + rows, x0:x0 + width] += patch
    return frame + rng.normal(0.0, sigma, frame.shape)


def _tag_rows(f_hz, rows, phase=0.4, exposure_s=2e-4, depth=0.5):
    m = row_means(Square(f_hz, phase_rad=phase), CAM, exposure_s=exposure_s)
    return 1 - depth + depth * m[100:100 + rows] / m.max()


@pytest.mark.slow
def test_f_statistic_false_alarm_rate_matches_its_level_over_1e4_noise_only_blobs():
    # Noise-only blobs: 8 column strips × 60 rows of white noise on a flat light. The strips'
    # noise estimate makes F ~ F(2, dof) exactly; the rate of p <= α over 10⁴ draws lies in its
    # Wilson 95% interval around α (and the threshold statistic is F's isf).
    rng = np.random.default_rng(20)
    rows, strips, draws, alpha = 60, 8, 10_000, 0.01
    nu = 4.3 / rows
    base = nuisance(rows, degree=3)
    widths = np.full(strips, 7.0)
    hits = 0
    for _ in range(draws):
        y = 1.0 + rng.normal(0.0, 1.0, (strips, rows)) / np.sqrt(widths[:, None])
        noise = strip_noise([ToneModel(yk, base) for yk in y], widths, cycles_per_row=nu)
        fit = tone_test(y.mean(axis=0), cycles_per_row=nu, base=base, noise=noise)
        hits += fit.p_value <= alpha
        if _ == 0:
            assert fit.dof == noise[1] and noise[1] > 300
            assert (fit.statistic >= threshold_statistic(alpha, fit.dof)) == (fit.p_value <= alpha)
    lo, hi = wilson_interval(hits, draws)
    assert lo <= alpha <= hi, (hits, lo, hi)


def test_the_residual_f_test_is_exact_for_a_single_profile():
    # Without strips the test is the classical nested-model F test: p-values uniform under H0.
    rng = np.random.default_rng(3)
    p = [tone_test(rng.normal(size=48) + np.linspace(0, 2, 48) ** 2, cycles_per_row=0.13).p_value
         for _ in range(4000)]
    assert scipy.stats.kstest(p, "uniform").pvalue > 1e-3


def test_a_three_period_blob_at_14_db_is_found():
    # 3 band periods over a 66-row patch, 2.5% deep, in noise that puts Eq. 3.6's SNR at about
    # 14 dB: the CFAR rule finds it in every draw; the thesis's rule, whose Hann window needs
    # 3 cycles to clear DC, misses most of them.
    rows = 66
    f = 3.0 / (rows * TAU)
    plan = [f, 1.9 * f, 2.9 * f]
    found_cfar = found_snr = 0
    snrs = []
    for seed in range(20):
        frame = _patch_frame(_tag_rows(f, rows, phase=0.3 * seed, depth=0.025), sigma=0.04,
                             seed=seed)
        spectra = []
        dets = detect(frame, camera=CAM, candidates_hz=plan, spectra=spectra)
        assert spectra[0].samples == rows
        snrs.append(spectra[0].snr_db[0])
        found_cfar += [d.led_id for d in dets] == [0]
        found_snr += [d.led_id for d in detect(frame, camera=CAM, candidates_hz=plan,
                                                decision="snr")] == [0]
    assert 13.5 <= np.median(snrs) <= 16, snrs
    assert found_cfar >= 19, (found_cfar, snrs)
    assert found_snr <= found_cfar - 10


def test_a_textured_bright_patch_with_energy_at_a_candidate_gets_no_id():
    # A doorway-like bright patch: wavy stripes whose row period is the candidate's band period
    # but whose phase drifts across the columns (wood grain, a lit texture). Its row profile has
    # a line at the candidate above 14 dB, but the strips see different band phases: no id.
    rows, f = 90, 1 / (12.0 * TAU)
    y = np.arange(rows)[:, None]
    x = np.arange(WIDTH)[None, :]
    for seed in range(4):
        rng = np.random.default_rng(seed)
        drift = rng.uniform(0.6, 1.2) * np.sin(2 * np.pi * x / rng.uniform(25, 60) + rng.uniform(0, 6))
        texture = 1 + 0.4 * np.cos(2 * np.pi * (y / 12.0 + drift) + rng.uniform(0, 6))
        frame = _patch_frame(np.ones(rows), texture=texture, sigma=0.003, seed=seed)
        spectra = []
        dets = detect(frame, camera=CAM, candidates_hz=[f, 2.3 * f], spectra=spectra)
        assert spectra[0].snr_db[0] >= 14  # spectral energy at the candidate
        assert dets == []


def test_a_tag_not_among_the_candidates_gets_no_neighbours_id():
    # The real rig's case: a 2500 Hz-like tag with candidates 20% below and above it. Its
    # least-squares frequency is far from both, so neither id is given.
    rows = 80
    f = 5.0 / (rows * TAU)
    frame = _patch_frame(_tag_rows(f, rows), sigma=0.01)
    assert [d.led_id for d in detect(frame, camera=CAM, candidates_hz=[f, 1.8 * f])] == [0]
    assert detect(frame, camera=CAM, candidates_hz=[0.8 * f, 1.2 * f]) == []


def test_a_two_period_dome_blobs_frequency_is_its_least_squares_line():
    # 2 periods of a 40% duty square wave over a 20-row dome-like blob with its outline: the
    # fit lands within 2.5% of the tag in every draw. The periodogram of the nuisance-free
    # residual alone put 11 of these 12 fits 27–29% above it (the nuisance takes part of the
    # tone), at a larger residual than the candidate's own start reaches.
    rows, nu, duty = 20, 0.1, 0.4
    n = np.arange(rows)
    dome = np.sqrt(np.clip(1 - ((n - (rows - 1) / 2) / (rows / 2)) ** 2, 0, None))
    base = nuisance(rows, degree=3, outline=20 * dome)
    for seed in range(6):
        for phase in (0.125, 0.375):   # cycles
            square = (np.mod(nu * n + phase, 1) < duty).astype(float)
            y = dome * (0.4 + 0.6 * square) + np.random.default_rng(seed).normal(0, 0.01, rows)
            fit = fit_frequency(ToneModel(y, base), cycles_per_row=nu * 1.02,
                                span_cycles=0.03 * nu + 3 / rows)
            assert fit.cycles_per_row == pytest.approx(nu, rel=0.025), (seed, phase)


def test_fitted_frequency_is_within_its_cramer_rao_sigma():
    # A clean sinusoid in white noise: the least-squares frequency's error over draws has the
    # spread of the Cramér–Rao bound (within 30%), far below a bin.
    rng = np.random.default_rng(5)
    n, nu, amp = 80, 0.0731, 1.0
    base = nuisance(n, degree=3)
    errors, sigmas = [], []
    for _ in range(300):
        y = amp * np.cos(2 * np.pi * nu * np.arange(n) + rng.uniform(0, 6)) + rng.normal(0, 0.5, n)
        fit = fit_frequency(ToneModel(y, base), cycles_per_row=nu * 1.01,
                            span_cycles=0.05 * nu + 1 / n)
        errors.append(fit.cycles_per_row - nu)
        sigmas.append(frequency_crb(fit))
    bound = np.sqrt(12 / ((2 * np.pi) ** 2 * (amp ** 2 / (2 * 0.25)) * n * (n * n - 1)))
    assert np.std(errors) == pytest.approx(bound, rel=0.3)
    assert np.median(sigmas) == pytest.approx(bound, rel=0.2)
    assert abs(np.mean(errors)) < 0.3 * bound


@pytest.mark.slow
def test_noise_only_discs_test_at_its_level_and_false_ids_at_most_nominal():
    # Unmodulated discs in noise through the whole detector: the test's p-values (before the
    # checks) fall below α at the rate α — the disc's outline is a nuisance regressor, so its
    # shape does not leak into the tone — and the false ids per region are no more than α.
    from vlcsim.detect.synthetic import DiscLed, band_frame

    cam = get_preset("iphone6").scaled(160, 120)
    alpha, draws, hits, below = 0.05, 600, 0, 0
    for k in range(draws):
        frame = band_frame(cam, leds=[DiscLed((80, 60), 22, Constant(1.0))], ambient=0.05,
                           noise_sigma=0.05, seed=k)
        spectra = []
        hits += len(detect(frame, camera=cam, candidates_hz=[1500.0], false_alarm=alpha,
                           spectra=spectra))
        below += spectra[0].p_value[0] <= alpha
    lo, hi = wilson_interval(below, draws)
    assert lo <= alpha <= hi, (below, lo, hi)
    assert wilson_interval(hits, draws)[0] <= alpha


def test_cfar_detections_carry_p_value_sigma_and_coherence():
    rows = 80
    f = 6.0 / (rows * TAU)
    (d,) = detect(_patch_frame(_tag_rows(f, rows), sigma=0.01), camera=CAM, candidates_hz=[f])
    assert d.decision == "cfar" and 0 <= d.p_value <= 1e-3
    assert abs(d.peak_frequency_hz - f) < 4 * d.frequency_sigma_hz + 0.01 * f
    assert d.coherence > 0.9
    old = detect(_patch_frame(_tag_rows(f, rows), sigma=0.01), camera=CAM, candidates_hz=[f],
                 decision="snr")
    assert old[0].decision == "snr" and old[0].p_value is None


def test_bad_cfar_parameters_are_refused():
    frame = _patch_frame(np.ones(40))
    for kwargs in ({"decision": "glrt"}, {"false_alarm": 0.0}, {"false_alarm": 1.5},
                   {"frequency_tolerance": -0.1}, {"min_periods": 0.1}):
        with pytest.raises(ParameterError):
            detect(frame, camera=CAM, candidates_hz=[1000.0], **kwargs)
    with pytest.raises(ParameterError):
        candidate_level(2.0, 3)


def test_eq_3_6_snr_follows_its_hann_closed_form():
    # Eq. 3.6 on a Hann-windowed tone of amplitude A in white noise σ: SNR = A²N/(6σ²) + 1
    # (what the limits' bounds take the labels' SNR to mean).
    rng = np.random.default_rng(1)
    n, amp, sigma = 64, 1.0, 0.6
    nu = 9.2 / n
    vals = [analyze(amp * np.cos(2 * np.pi * nu * np.arange(n) + rng.uniform(0, 6))
                    + rng.normal(0, sigma, n), row_time_s=1.0, candidates_hz=[nu]).snr_db[0]
            for _ in range(200)]
    expected = 10 * np.log10(amp ** 2 * n / (6 * sigma ** 2) + 1)
    assert np.mean(vals) == pytest.approx(expected, abs=1.0)
