"""vlcsim.sensor.electronics: linearity, photon transfer, full well and ADC, row/column noise.

Statistical bounds are 5 standard errors of the estimate, computed from the configured noise.
"""

from dataclasses import replace

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.sensor import NoiseSwitches, apply_sensor, expose_photons, photons_per_radiance

CAM = get_preset("iphone6").cropped(96, 64)


def _flat(value, cam=CAM, channels=3):
    shape = (cam.height, cam.width) + ((channels,) if channels == 3 else ())
    return np.full(shape, value, np.float32)


def _mean_sigma_e(cam, lam):
    """Standard error (e⁻) of a mono frame's mean charge at mean λ (dark current off)."""
    n = cam.width * cam.height
    pixel = lam + (lam * cam.prnu) ** 2 + cam.read_noise_e ** 2 + cam.dsnu_e ** 2
    return np.sqrt(pixel / n + cam.column_fpn_e ** 2 / cam.width
                   + cam.row_noise_e ** 2 / cam.height)


def test_mean_linear_in_exposure_and_radiance_until_full_well():
    cam = replace(CAM, base_gain_dn_per_e=0.1)  # ADC range 9590 e- > full well 4500 e-
    per = photons_per_radiance(cam, 1.0)[1] * cam.quantum_efficiency[1]  # e- per (L·t)
    for i, e in enumerate([200, 400, 800, 1600, 3200]):
        for t in (1e-3, 4e-3):  # the same L·t two ways: reciprocity
            out = apply_sensor(_flat(e / per / t, cam, 1), camera=cam, exposure_s=t, seed=i,
                               noise=NoiseSwitches(dark_current=False), falloff=False)
            assert abs(out.electrons.mean() - e) < 5 * _mean_sigma_e(cam, e), (e, t)
    # above the full well the signal stops at it; read noise and offsets average out
    out = apply_sensor(_flat(20000 / per / 1e-3, cam, 1), camera=cam, exposure_s=1e-3, seed=9,
                       noise=NoiseSwitches(dark_current=False), falloff=False)
    assert abs(out.electrons.mean() - cam.full_well_e) < 5 * _mean_sigma_e(cam, 0.0)


def test_photon_transfer_variance_is_k_mean_plus_read_noise():
    cam = replace(get_preset("iphone6").cropped(128, 128), dsnu_e=2.0, column_fpn_e=2.0)
    iso = 200.0  # K = 1.33 DN/e-: 600 photons stay below the white level
    k = cam.gain_dn_per_e(iso)
    pairs = 4
    for i, photons in enumerate([0.0, 100.0, 300.0, 600.0]):
        variances = []
        for j in range(pairs):
            a, b = (expose_photons(_flat(photons, cam, 1), camera=cam, iso=iso, exposure_s=1e-3,
                                   seed=8 * i + 2 * j + s, output="raw").raw_dn.astype(float)
                    for s in range(2))
            variances.append(0.5 * np.var(a - b))
        # σ²_y = K²·(μ_e + μ_dark + σ²_read + σ²_row) + 1/12 (the fixed offsets cancel in a − b)
        signal_e = photons * cam.quantum_efficiency[1] + cam.dark_current_e_per_s * 1e-3
        predicted = k ** 2 * (signal_e + cam.read_noise_e ** 2 + cam.row_noise_e ** 2) + 1 / 12
        # relative standard error of the variance estimate: sqrt(2/N), N = 4·16384 → 0.55 %
        rel_se = np.sqrt(2 / (pairs * cam.width * cam.height))
        assert np.mean(variances) == pytest.approx(predicted, rel=5 * rel_se), photons


def test_full_well_reads_white_at_base_iso():
    # K = (white − black)/full well: exactly the full well maps to white, 99 % of it below
    qe = CAM.quantum_efficiency[1]
    fractions = np.array([0.5, 0.99, 1.0, 1.5], np.float32)
    photons = np.repeat(fractions * np.float32(CAM.full_well_e / qe), CAM.width // 4)
    photons = np.broadcast_to(photons, (CAM.height, CAM.width))
    span = CAM.white_level_dn - CAM.black_level_dn
    expected = np.minimum(fractions, 1) * span + CAM.black_level_dn
    cols = np.arange(4) * (CAM.width // 4)
    exact = expose_photons(photons, camera=CAM, exposure_s=1e-3, noise=NoiseSwitches.off(),
                           output="raw").raw_dn
    np.testing.assert_allclose(exact[0, cols], expected, rtol=1e-6)
    quantized = expose_photons(photons, camera=CAM, exposure_s=1e-3, output="raw",
                               noise=NoiseSwitches.only("quantization")).raw_dn
    np.testing.assert_array_equal(quantized[0, cols], np.round(expected))
    assert quantized[0, cols[1]] == 1013 < CAM.white_level_dn == quantized[0, cols[2]]
    assert CAM.saturation_capacity_e(CAM.base_iso) == pytest.approx(CAM.full_well_e, rel=1e-12)


def test_adc_clips_before_the_full_well_at_high_iso():
    iso = 4 * CAM.base_iso
    sat_e = CAM.saturation_capacity_e(iso)
    assert sat_e == pytest.approx(CAM.full_well_e / 4)
    e = np.linspace(0, 0.5, CAM.width, dtype=np.float32) * np.float32(CAM.full_well_e)
    photons = np.broadcast_to(e / np.float32(CAM.quantum_efficiency[1]), (CAM.height, CAM.width))
    out = expose_photons(photons, camera=CAM, exposure_s=1e-3, iso=iso, output="raw",
                         noise=NoiseSwitches.only("quantization"))
    k = CAM.gain_dn_per_e(iso)
    expected = np.minimum(np.round(k * e + CAM.black_level_dn), CAM.white_level_dn)
    np.testing.assert_array_equal(out.raw_dn[0], expected)
    assert 0.4 < np.mean(out.raw_dn[0] == CAM.white_level_dn) < 0.6  # half the ramp clips
    noisy = expose_photons(photons, camera=CAM, exposure_s=1e-3, iso=iso, output="raw", seed=1)
    assert noisy.electrons.max() < CAM.full_well_e  # the charge itself never reached the well


def test_row_noise_shows_only_in_row_means():
    cam = replace(CAM.cropped(64, 48), row_noise_e=3.0)
    iso = 400.0
    frames = [expose_photons(_flat(200.0, cam, 1), camera=cam, iso=iso, seed=s, exposure_s=1e-3,
                             noise=NoiseSwitches.only("row"), output="raw").raw_dn
              for s in range(20)]
    dn = frames[0].astype(np.float64)  # unquantized float DN
    assert frames[0].dtype == np.float32
    within_row = dn - dn.mean(axis=1, keepdims=True)
    assert np.max(np.abs(within_row)) < 1e-3  # every pixel of a row has the same offset
    assert np.ptp(dn.mean(axis=0)) < 1e-3  # columns see the same offsets: no column structure
    sigma_dn = cam.row_noise_e * cam.gain_dn_per_e(iso)
    row_means = np.concatenate([f.mean(axis=1) for f in frames])  # 960 offsets
    mean_dn = 200 * cam.quantum_efficiency[1] * cam.gain_dn_per_e(iso) + cam.black_level_dn
    assert np.std(row_means - mean_dn) == pytest.approx(sigma_dn, rel=5 / np.sqrt(2 * 960))


def test_row_noise_adds_its_variance_to_the_row_means_with_every_source_on():
    cam = replace(CAM.cropped(64, 48), row_noise_e=3.0)
    iso, frames = 400.0, 40
    sigma_dn = cam.row_noise_e * cam.gain_dn_per_e(iso)
    rm = []
    for noise in (NoiseSwitches(row=False), NoiseSwitches()):
        f = np.stack([expose_photons(_flat(200.0, cam, 1), camera=cam, iso=iso, seed=s,
                                     exposure_s=1e-3, noise=noise, output="raw").raw_dn
                      for s in range(frames)]).astype(float)
        rows = f.mean(axis=2) - f.mean(axis=(1, 2))[:, None]
        rm.append(np.var(rows, axis=1, ddof=1).mean())
    # each variance of 47 d.o.f., averaged over 40 frames: relative SE sqrt(2/(40·47)) = 3.3 %
    se = np.sqrt(2 / (frames * 47)) * np.hypot(rm[0], rm[1])
    assert abs(rm[1] - rm[0] - sigma_dn ** 2) < 5 * se


def test_column_fpn_is_fixed_and_prnu_map_is_the_same_every_frame():
    cam = replace(get_preset("iphone6").cropped(160, 64), column_fpn_e=4.0)
    noise = NoiseSwitches.only("column", "prnu")
    kw = dict(camera=cam, iso=200, noise=noise, exposure_s=1e-3, output="raw")
    a, b = (expose_photons(_flat(1000.0, cam, 1), seed=s, **kw).raw_dn for s in (1, 2))
    np.testing.assert_array_equal(a, b)  # fixed pattern: no temporal change
    other = expose_photons(_flat(1000.0, cam, 1), seed=1, sensor_seed=7, **kw).raw_dn
    assert np.any(other != a)  # another sensor, another pattern
    col = (a.astype(float) - cam.black_level_dn).mean(axis=0) / cam.gain_dn_per_e(200)
    prnu_in_col_mean = 1000 * cam.quantum_efficiency[1] * cam.prnu / np.sqrt(cam.height)
    # std of 160 column means: relative SE 1/sqrt(2·159) = 5.6 %
    assert np.std(col) == pytest.approx(np.hypot(4.0, prnu_in_col_mean), rel=5 / np.sqrt(318))


def test_low_counts_are_poisson():
    lam = 4.0
    out = expose_photons(_flat(lam / CAM.quantum_efficiency[1], CAM, 1), camera=CAM,
                         exposure_s=1e-3, noise=NoiseSwitches.only("shot"), seed=2, output="raw")
    e = out.electrons
    n = e.size
    np.testing.assert_array_equal(e, np.round(e))  # whole electrons
    assert abs(e.mean() - lam) < 5 * np.sqrt(lam / n)
    assert abs(e.var() - lam) < 5 * np.sqrt((lam + 2 * lam ** 2) / n)  # Var(s²) = (μ₄ − σ⁴)/n


def test_scaled_camera_gives_same_dn_and_binned_noise():
    full = get_preset("generic640").cropped(128, 96)
    small = full.scaled(32)
    assert small.frame_period_s == pytest.approx(full.frame_period_s)
    kw = dict(exposure_s=1e-3, iso=800, falloff=False)
    mean_full = apply_sensor(_flat(0.2, full), camera=full, noise=NoiseSwitches.off(), **kw)
    mean_small = apply_sensor(_flat(0.2, small), camera=small, noise=NoiseSwitches.off(), **kw)
    assert mean_small.raw_dn.mean() == pytest.approx(mean_full.raw_dn.mean(), rel=1e-6)
    # a binned pixel averages n = 16 pixels: temporal variance (in DN) drops 16 times
    noise = NoiseSwitches(row=False, column=False, prnu=False, dsnu=False, quantization=False)
    v, samples = [], []
    for cam, pairs in ((full, 2), (small, 16)):
        d = [np.subtract(*(apply_sensor(_flat(0.2, cam), camera=cam, noise=noise, seed=2 * p + s,
                                        **kw).raw_dn.astype(float) for s in range(2)))
             for p in range(pairs)]
        v.append(0.5 * np.var(d))
        samples.append(pairs * 3 * cam.width * cam.height)
    rel_se = np.sqrt(2 / samples[0] + 2 / samples[1])  # 1.6 %
    assert v[0] / v[1] == pytest.approx(16, rel=5 * rel_se)
