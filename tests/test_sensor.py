"""Sensor model: radiometry closed form, photon transfer, row noise, encodings, seeds, errors."""

import importlib.util
from dataclasses import replace
from pathlib import Path

import colour
import numpy as np
import pytest
from scipy import constants, stats

from vlcsim.camera import CHANNEL_WAVELENGTHS_M, get_preset
from vlcsim.errors import ParameterError
from vlcsim.sensor import (
    NoiseSwitches,
    _poisson_alias_table,
    _poisson_small,
    _standard_normal,
    apply_sensor,
    decode_image,
    expose_photons,
    lens_falloff,
    photons_per_radiance,
)

CAM = get_preset("iphone6").cropped(96, 64)
EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _flat(value, cam=CAM, channels=3):
    shape = (cam.height, cam.width) + ((channels,) if channels == 3 else ())
    return np.full(shape, value, np.float32)


def _load_experiment(name):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_radiometry_matches_closed_form():
    # H = (π/4)·T·L·t/N², photons = H·A·λ/(h·c), electrons = QE·photons; raw = K·e + black.
    L, t, iso = np.float32(0.8), 2e-3, 100.0
    out = apply_sensor(_flat(L), camera=CAM, exposure_s=t, iso=iso,
                       noise=NoiseSwitches.off(), falloff=False, output="raw")
    lam = np.array(CHANNEL_WAVELENGTHS_M)
    photons = (np.pi / 4 * CAM.lens_transmittance * L * t / CAM.f_number ** 2
               * CAM.pixel_pitch_m ** 2 * lam / (constants.h * constants.c))
    electrons = photons * np.array(CAM.quantum_efficiency)
    np.testing.assert_allclose(out.electrons[0, 0], electrons, rtol=1e-5)
    np.testing.assert_allclose(out.raw_dn[0, 0],
                               CAM.gain_dn_per_e(iso) * electrons + CAM.black_level_dn, rtol=1e-5)
    np.testing.assert_allclose(photons_per_radiance(CAM, t) * L, photons, rtol=1e-7)


def test_mean_linear_in_exposure_and_radiance_until_full_well():
    cam = replace(CAM, base_gain_dn_per_e=0.1)  # ADC range 9590 e- > full well 4500 e-
    per = photons_per_radiance(cam, 1.0)[1] * cam.quantum_efficiency[1]  # e- per (L·t)
    means = []
    products = np.array([200, 400, 800, 1600, 3200, 20000]) / per
    for i, lt in enumerate(products):
        for L, t in ((lt / 1e-3, 1e-3), (lt / 4e-3, 4e-3)):  # same L·t two ways
            out = apply_sensor(_flat(L, cam, 1), camera=cam, exposure_s=t, seed=i,
                               noise=NoiseSwitches(dark_current=False), falloff=False)
            means.append(out.electrons.mean())
    means = np.array(means).reshape(-1, 2)
    expected = products * per
    np.testing.assert_allclose(means[:5, 0], expected[:5], rtol=0.01)
    np.testing.assert_allclose(means[:5, 1], expected[:5], rtol=0.01)  # reciprocity
    # above the full well the signal stops at it (read noise and offsets average out)
    assert abs(means[5].mean() - cam.full_well_e) < 0.01 * cam.full_well_e


def test_photon_transfer_variance_is_k_mean_plus_read_noise():
    cam = replace(get_preset("iphone6").cropped(128, 128), dsnu_e=2.0, column_fpn_e=2.0)
    iso = 200.0  # K = 1.42 DN/e-: 600 photons stay below the white level
    k = cam.gain_dn_per_e(iso)
    for i, photons in enumerate([0.0, 100.0, 300.0, 600.0]):
        frames = [expose_photons(_flat(photons, cam, 1), camera=cam, iso=iso, seed=2 * i + j,
                                 exposure_s=1e-3, output="raw").raw_dn.astype(float)
                  for j in range(2)]
        mean_dn = 0.5 * (frames[0].mean() + frames[1].mean()) - cam.black_level_dn
        temporal = 0.5 * np.var(frames[0] - frames[1])
        predicted = (k * mean_dn + k ** 2 * (cam.read_noise_e ** 2 + cam.row_noise_e ** 2)
                     + 1 / 12)
        # 16384 pixels: the variance estimate's relative standard error is sqrt(2/N) ≈ 1.1 %
        assert temporal == pytest.approx(predicted, rel=0.05), photons


def test_photon_transfer_experiment_recovers_configured_values():
    pt = _load_experiment("photon_transfer")
    res = pt.run(camera_name="iphone6", size=64, steps=30)
    for q in pt.QUANTITIES:
        r = res[q]
        assert abs(r["recovered"] - r["configured"]) <= 0.03 * r["configured"], (q, r)
        assert abs(r["emva1288"] - r["configured"]) <= 0.03 * r["configured"], (q, r)
    # the EMVA saturation point sits below the hard clip, by about 2.3 temporal σ
    sat = res["saturation_capacity_e"]
    assert sat["configured"] < sat["clip_e"] - 2 * np.sqrt(sat["clip_e"])


def test_row_noise_shows_only_in_row_means():
    cam = replace(CAM.cropped(64, 48), row_noise_e=3.0)
    iso = 400.0
    out = expose_photons(_flat(200.0, cam, 1), camera=cam, iso=iso, seed=3,
                         noise=replace(NoiseSwitches.only("row")), output="raw")
    dn = out.raw_dn.astype(np.float64)  # unquantized float DN
    assert out.raw_dn.dtype == np.float32
    within_row = dn - dn.mean(axis=1, keepdims=True)
    assert np.max(np.abs(within_row)) < 1e-3  # every pixel of a row has the same offset
    col_means = dn.mean(axis=0)
    assert np.ptp(col_means) < 1e-3  # columns see the same offsets: no column structure
    sigma_dn = cam.row_noise_e * cam.gain_dn_per_e(iso)
    assert np.std(dn.mean(axis=1)) == pytest.approx(sigma_dn, rel=0.3)  # 48 rows
    # with every other source on, the row noise still adds its variance to the row means only
    base = NoiseSwitches(row=False)
    rm = []
    for noise in (base, NoiseSwitches()):
        frames = [expose_photons(_flat(200.0, cam.cropped(64, 48), 1), camera=cam, iso=iso,
                                 seed=s, noise=noise, output="raw").raw_dn.astype(float)
                  for s in range(40)]
        rm.append(np.mean([np.var(f.mean(axis=1) - f.mean()) for f in frames]))
    assert rm[1] - rm[0] == pytest.approx(sigma_dn ** 2, rel=0.25)


def test_column_fpn_is_fixed_and_prnu_map_is_the_same_every_frame():
    cam = replace(CAM, column_fpn_e=4.0)
    noise = NoiseSwitches.only("column", "prnu")
    a, b = (expose_photons(_flat(1000.0, cam, 1), camera=cam, iso=200, seed=s, noise=noise,
                           output="raw").raw_dn for s in (1, 2))
    np.testing.assert_array_equal(a, b)  # fixed pattern: no temporal change
    other = expose_photons(_flat(1000.0, cam, 1), camera=cam, iso=200, seed=1, noise=noise,
                           output="raw", sensor_seed=7).raw_dn
    assert np.any(other != a)  # another sensor, another pattern
    col = (a.astype(float) - cam.black_level_dn).mean(axis=0) / cam.gain_dn_per_e(200)
    prnu_in_col_mean = 1000 * cam.prnu / np.sqrt(cam.height)
    assert np.std(col - col.mean()) == pytest.approx(np.hypot(4.0, prnu_in_col_mean), rel=0.3)


@pytest.mark.parametrize("output", ["srgb", "gamma"])
def test_encodings_round_trip_through_colour_science(output):
    ramp = np.linspace(0, 1.2, CAM.width, dtype=np.float32)[None, :].repeat(CAM.height, 0)
    out = apply_sensor(ramp * 30, camera=CAM, exposure_s=1e-3, iso=800, output=output,
                       bit_depth_out=16, noise=NoiseSwitches.only("quantization"),
                       falloff=False)
    linear = np.clip((out.raw_dn - CAM.black_level_dn)
                     / (CAM.white_level_dn - CAM.black_level_dn), 0, 1)
    v = out.image.astype(np.float64) / 65535
    if output == "srgb":
        decoded = colour.cctf_decoding(v, function="sRGB")
    else:
        decoded = colour.gamma_function(v, 2.2)
    np.testing.assert_allclose(decoded, linear, atol=2e-4)
    np.testing.assert_allclose(decode_image(out.image, output=output), decoded, atol=1e-12)
    assert out.image.max() == 65535 and out.image.dtype == np.uint16


def test_eq_2_1_gamma_8_bit():
    out = apply_sensor(_flat(5.0), camera=CAM, exposure_s=1e-3, iso=300, falloff=False,
                       noise=NoiseSwitches.only("quantization"))
    raw = out.raw_dn.astype(float)
    x = (raw - CAM.black_level_dn) / (CAM.white_level_dn - CAM.black_level_dn)
    np.testing.assert_array_equal(out.image, np.round(255 * x ** (1 / 2.2)).astype(np.uint8))


def test_same_seed_same_bytes_and_different_seed_differs():
    rad = np.random.default_rng(0).random((CAM.height, CAM.width, 3), np.float32) * 3
    rad[:10] *= 1e-3  # dark rows exercise the exact Poisson branch
    a, b, c = (apply_sensor(rad, camera=CAM, exposure_s=1e-3, iso=800, seed=s)
               for s in (5, 5, 6))
    assert a.image.tobytes() == b.image.tobytes()
    assert a.raw_dn.tobytes() == b.raw_dn.tobytes()
    assert a.image.tobytes() != c.image.tobytes()


def test_low_counts_are_poisson():
    cam = CAM.cropped(96, 64)
    out = expose_photons(_flat(4.0 / cam.quantum_efficiency[1], cam, 1), camera=cam,
                         noise=NoiseSwitches.only("shot"), seed=2, output="raw")
    e = out.electrons
    np.testing.assert_array_equal(e, np.round(e))  # whole electrons
    assert e.mean() == pytest.approx(4.0, rel=0.05)
    assert e.var() == pytest.approx(4.0, rel=0.1)


def test_full_well_and_adc_clip():
    out = apply_sensor(_flat(1e4), camera=CAM, exposure_s=1e-2, iso=CAM.base_iso)
    assert np.all(out.raw_dn == CAM.white_level_dn)
    assert np.all(out.image == 255)
    assert out.electrons.max() < CAM.full_well_e + 10 * CAM.read_noise_e


def test_lens_falloff_cos4_and_vignetting():
    cam = get_preset("generic640").scaled(64)
    f = lens_falloff(cam)
    tan2 = (31.5 / cam.fx_px) ** 2 + (23.5 / cam.fy_px) ** 2
    corner = (32 / cam.fx_px) ** 2 + (24 / cam.fy_px) ** 2
    expected = (1 + tan2) ** -2 * (1 - (1 - cam.vignetting_corner) * tan2 / corner)
    assert f[0, 0] == pytest.approx(expected, rel=1e-6)
    assert f.max() == pytest.approx(1.0, abs=1e-3)


def test_scaled_camera_gives_same_dn_and_binned_noise():
    full = get_preset("generic640").cropped(128, 96)
    small = full.scaled(32)
    assert small.frame_period_s == pytest.approx(full.frame_period_s)
    kw = dict(exposure_s=1e-3, iso=800, falloff=False)
    mean_full = apply_sensor(_flat(0.2, full), camera=full, noise=NoiseSwitches.off(), **kw)
    mean_small = apply_sensor(_flat(0.2, small), camera=small, noise=NoiseSwitches.off(), **kw)
    assert mean_small.raw_dn.mean() == pytest.approx(mean_full.raw_dn.mean(), rel=1e-4)
    # a binned pixel averages n = 16 pixels: temporal variance (in DN) drops 16 times
    noise = NoiseSwitches(row=False, column=False, prnu=False, dsnu=False, quantization=False)
    v = []
    for cam in (full, small):
        a, b = (apply_sensor(_flat(0.2, cam), camera=cam, noise=noise, seed=s, **kw).raw_dn
                for s in (1, 2))
        v.append(0.5 * np.var(a.astype(float) - b))
    assert v[0] / v[1] == pytest.approx(16, rel=0.1)


def test_bayer_mosaic_demosaics_to_the_right_colours():
    rgb = np.array([3.0, 2.0, 1.0], np.float32)
    for pattern in ("RGGB", "BGGR", "GRBG", "GBRG"):
        cam = replace(CAM, bayer_pattern=pattern)
        noise = NoiseSwitches.only("quantization")
        ref = apply_sensor(_flat(rgb), camera=cam, exposure_s=1e-3, iso=400, noise=noise,
                           falloff=False)
        bay = apply_sensor(_flat(rgb), camera=cam, exposure_s=1e-3, iso=400, noise=noise,
                           falloff=False, bayer=True)
        assert bay.raw_dn.shape == (cam.height, cam.width)
        inner = (slice(2, -2), slice(2, -2))
        np.testing.assert_allclose(bay.image[inner].mean(axis=(0, 1)),
                                   ref.image[inner].mean(axis=(0, 1)), atol=1.0)


@pytest.mark.parametrize("kwargs", [
    {"iso": -100}, {"iso": 0}, {"exposure_s": 0}, {"exposure_s": -1e-3}, {"bit_depth_out": 12},
    {"output": "jpeg"}, {"seed": -1}, {"seed": 1.5}, {"gamma": 0},
    {"noise": NoiseSwitches(quantization=False), "bayer": True},
])
def test_bad_sensor_parameters_one_line_errors(kwargs):
    with pytest.raises(ParameterError) as err:
        apply_sensor(_flat(1.0), camera=CAM, **kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("field,value", [
    ("f_number", 0), ("f_number", -2), ("bit_depth", 0), ("bit_depth", 17), ("full_well_e", 0),
    ("read_noise_e", -1), ("prnu", -0.1), ("lens_transmittance", 1.5), ("base_iso", 0),
    ("quantum_efficiency", (0.5, 0.5)), ("quantum_efficiency", (0.5, 0.5, 1.5)),
    ("black_level_dn", 2000), ("bayer_pattern", "RGBG"), ("base_gain_dn_per_e", 0),
])
def test_bad_camera_parameters_one_line_errors(field, value):
    with pytest.raises(ParameterError) as err:
        replace(CAM, **{field: value})
    assert "\n" not in str(err.value) and field in str(err.value)


def test_bad_radiance_is_refused():
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(np.zeros((10, 10, 3), np.float32), camera=CAM)
    bad = _flat(1.0)
    bad[3, 3, 1] = np.nan
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(bad, camera=CAM)
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(-_flat(1.0), camera=CAM)


def test_metadata_records_parameters():
    out = apply_sensor(_flat(1.0), camera=CAM, exposure_s=1e-3, iso=640, seed=9)
    md = out.metadata
    assert md["iso"] == 640 and md["seed"] == 9 and md["camera"] == CAM.name
    assert md["gain_dn_per_e"] == pytest.approx(CAM.gain_dn_per_e(640))
    assert md["noise"]["row"] is True


def _alias_pmf(m):
    """The distribution the packed alias row m implies: column j w.p. 1/128, kept if u < prob.

    A full cell is stored as ``0·2¹¹ + j``: prob 0, so it always gives its alias field, j.
    """
    row = _poisson_alias_table().reshape(-1, 128)[m]
    keep = (row >> np.uint64(11)).astype(np.float64) / 2.0 ** 53
    alias = (row & np.uint64(127)).astype(int)
    pmf = np.zeros(128)
    np.add.at(pmf, np.arange(128), keep / 128)
    np.add.at(pmf, alias, (1 - keep) / 128)
    return pmf


@pytest.mark.parametrize("m", [0, 1, 7, 80, 255, 399])
def test_poisson_alias_table_is_the_exact_pmf(m):
    pmf = stats.poisson.pmf(np.arange(128), m / 16)
    # float64 precision: scipy's pmf itself sums to 1 within ~2e-15 (the remainder sits on the mode)
    np.testing.assert_allclose(_alias_pmf(m), pmf, rtol=0, atol=5e-15)


@pytest.mark.parametrize("lam", [0.0, 0.03, 0.0624, 0.7, 3.7, 5.06, 12.3, 24.99])
def test_poisson_sampler_matches_scipy(lam):
    lam32 = np.float32(lam)
    x = _poisson_small(np.full(200_000, lam32, np.float32), np.random.Generator(np.random.SFC64(1)))
    np.testing.assert_array_equal(x, np.round(x))
    if lam == 0:
        assert not x.any()
        return
    counts = np.bincount(x.astype(int))
    k = np.arange(counts.size)
    expected = stats.poisson.pmf(k, float(lam32)) * x.size
    # pool the sparse tails so every chi-square cell expects >= 20 draws
    keep = expected >= 20
    obs = np.append(counts[keep], x.size - counts[keep].sum())
    exp = np.append(expected[keep], x.size - expected[keep].sum())
    obs, exp = (obs[:-1], exp[:-1]) if exp[-1] < 20 else (obs, exp)
    chi2 = np.sum((obs - exp) ** 2 / exp)
    assert stats.chi2.sf(chi2, max(obs.size - 1, 1)) > 1e-3, (lam, chi2)
    sigma = np.sqrt(lam32 / x.size)
    assert abs(x.mean() - lam32) < 5 * sigma


def test_poisson_sampler_on_a_ramp_has_exact_moments():
    # every λ distinct (grid rows and remainders all exercised): Σx ~ Poisson(Σλ)
    lam = np.linspace(0, 24.999, 400_000, dtype=np.float32)
    x = _poisson_small(lam, np.random.Generator(np.random.SFC64(2)))
    total = lam.astype(np.float64).sum()
    assert abs(x.sum() - total) < 5 * np.sqrt(total)
    resid = (x - lam) ** 2 - lam  # E = 0, Var = 2λ² + λ
    assert abs(resid.sum()) < 5 * np.sqrt(np.sum(2 * lam.astype(float) ** 2 + lam))


def test_box_muller_normals_match_scipy():
    z = np.empty(2 ** 20 + 1, np.float32)
    _standard_normal(np.random.Generator(np.random.SFC64(3)), out=z)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    h = (z.size + 1) // 2
    pairs = z[:h - 1].astype(float) ** 2 + z[h:].astype(float) ** 2  # chi-square(2) = Exp(2)
    assert stats.kstest(pairs, "expon", args=(0, 2)).pvalue > 1e-3
    assert abs(np.corrcoef(z[:h - 1], z[h:])[0, 1]) < 5 / np.sqrt(h)
    n_tail = np.count_nonzero(np.abs(z) > 4)
    expected = 2 * stats.norm.sf(4) * z.size
    assert abs(n_tail - expected) < 5 * np.sqrt(expected)
