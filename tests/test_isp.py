"""The phone ISP against closed forms: tone-curve inverse, identity white balance and colour matrix,
denoise factor, JPEG round-trip error by quality, raw files, the dither's first two moments, and
the lumia1020 dark patch (and its continuity in the digital gain)."""

from __future__ import annotations

import io
from dataclasses import replace

import numpy as np
import pytest

from vlcsim import isp
from vlcsim.errors import ParameterError


@pytest.mark.parametrize("curve", [isp.ToneCurve(), isp.ToneCurve(2.2, 3.6, 0.95),
                                   isp.ToneCurve(2.4, 1.5, 0.3), isp.ToneCurve(1.0, 6.0, None)])
def test_tone_curve_inverse_is_exact_and_ends_are_fixed(curve):
    x = np.linspace(0, 1, 2001)
    np.testing.assert_allclose(curve.inverse(curve(x)), x, atol=1e-9)
    assert curve(0.0) == 0.0 and curve(1.0) == pytest.approx(1.0)
    assert np.all(np.diff(curve(x)) > 0)


def test_toe_power_sets_the_slope_at_black():
    x = np.array([1e-4, 2e-4])
    for power, exponent in [(2.2, 1.0), (4.4, 2.0), (1.1, 0.5)]:
        y = isp.ToneCurve(2.2, power, 0.9)(x)
        assert np.log(y[1] / y[0]) / np.log(2) == pytest.approx(exponent, rel=1e-3)


def test_the_gamma_isp_is_the_sensors_gamma_output_and_neutral_is_linear():
    """``gamma`` develops a planar raw as the sensor's ``"gamma"`` output does,
    round(255·x^(1/2.2)); ``neutral`` as round(255·x)."""
    rng = np.random.default_rng(3)
    raw = rng.integers(64, 1024, (16, 16, 3)).astype(np.uint16)
    linear = isp.develop(raw, settings=isp.get_isp("neutral"), black_level_dn=64,
                         white_level_dn=1023).astype(float)
    assert np.max(np.abs(linear - np.rint(255 * (raw - 64.0) / 959))) <= 1
    out = isp.develop(raw, settings=isp.get_isp("gamma"), black_level_dn=64, white_level_dn=1023)
    expected = np.clip(np.rint(255 * ((raw - 64.0) / 959) ** (1 / 2.2)), 0, 255)
    assert np.max(np.abs(out - expected)) <= 1   # float32 in develop: a value on a .5 may round either way
    assert np.mean(out == expected) > 0.99


def _planar(rng, level=0.4, shape=(32, 32)):
    return (64 + level * 959 + rng.normal(0, 5, shape + (3,))).clip(0, 1023).astype(np.uint16)


def test_identity_white_balance_and_matrix_with_linear_curve_return_the_normalized_signal():
    rng = np.random.default_rng(0)
    raw = _planar(rng)
    s = isp.IspSettings(tone=isp.ToneCurve(1.0, 1.0, None))
    out = isp.develop(raw, settings=s, black_level_dn=64, white_level_dn=1023)
    expected = np.clip(np.rint((raw - 64.0) / 959 * 255), 0, 255)
    np.testing.assert_array_equal(out, expected)
    # Gains of 2 on R and a matrix that swaps G and B are what they say.
    s2 = replace(s, wb_gains=(2.0, 1.0, 1.0), ccm=((1, 0, 0), (0, 0, 1), (0, 1, 0)))
    out2 = isp.develop(raw, settings=s2, black_level_dn=64, white_level_dn=1023).astype(float)
    lin = (raw - 64.0) / 959 * 255
    np.testing.assert_allclose(out2[..., 0], np.clip(np.rint(2 * lin[..., 0]), 0, 255))
    np.testing.assert_array_equal(out2[..., 1], out[..., 2])


def test_gaussian_denoise_scales_white_noise_by_the_kernel_norm():
    rng = np.random.default_rng(1)
    raw = (512 + rng.normal(0, 40, (256, 256, 3))).astype(np.uint16)
    base = isp.IspSettings(tone=isp.ToneCurve(1.0, 1.0, None))
    for sigma in (1.0, 2.0):
        s = replace(base, denoise="gaussian", denoise_sigma_px=sigma)
        a = isp.develop(raw, settings=base, black_level_dn=0, white_level_dn=1023).astype(float)
        b = isp.develop(raw, settings=s, black_level_dn=0, white_level_dn=1023).astype(float)
        ratio = b[8:-8, 8:-8].std() / a[8:-8, 8:-8].std()
        # 8-bit rounding adds 1/12 code² to each; compare the noise above it
        expected = np.sqrt(isp.denoise_std_factor(sigma) ** 2 * (a.var() - 1 / 12) + 1 / 12) / a.std()
        assert ratio == pytest.approx(expected, rel=0.05)
        assert ratio < 0.35


def test_bayer_mosaic_of_a_flat_colour_demosaics_to_that_colour():
    raw = np.zeros((16, 16), np.uint16)
    raw[0::2, 0::2], raw[0::2, 1::2], raw[1::2, 0::2], raw[1::2, 1::2] = 300, 500, 500, 700
    for method in isp.DEMOSAIC_METHODS:
        rgb = isp.demosaic(raw, "RGGB", method=method)
        np.testing.assert_array_equal(rgb[4:-4, 4:-4].reshape(-1, 3).min(0), [300, 500, 700])
        np.testing.assert_array_equal(rgb[4:-4, 4:-4].reshape(-1, 3).max(0), [300, 500, 700])


def _psnr(a, b):
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return 10 * np.log10(255 ** 2 / mse)


def test_jpeg_error_falls_with_quality_and_is_bounded_by_the_quantization_steps():
    """Gray JPEG: each DCT coefficient is off by at most half its step Q, so by Parseval the rms
    pixel error is at most √(mean Q²)/2, plus ½ code of output rounding."""
    import io

    from PIL import Image

    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[0:96, 0:128]
    img = np.clip(128 + 80 * np.sin(xx / 7) * np.cos(yy / 5) + rng.normal(0, 6, xx.shape), 0, 255)
    img = img.astype(np.uint8)
    rms = {}
    for q in (50, 75, 90, 95):
        data = isp.encode_jpeg(img, quality=q)
        steps = np.asarray(Image.open(io.BytesIO(data)).quantization[0], dtype=float)
        rms[q] = np.sqrt(np.mean((isp.decode_jpeg(data).astype(float) - img) ** 2))
        assert rms[q] <= np.sqrt(np.mean(steps ** 2)) / 2 + 0.5
    assert rms[50] > rms[75] > rms[90] > rms[95]
    assert 20 * np.log10(255 / rms[95]) > 40  # PSNR at q = 95
    # Colour: chroma subsampling costs accuracy on colour detail at the same quality.
    rgb = np.stack([img, img[::-1], 255 - img], -1)
    full = isp.decode_jpeg(isp.encode_jpeg(rgb, quality=95, subsampling="4:4:4"))
    sub = isp.decode_jpeg(isp.encode_jpeg(rgb, quality=95, subsampling="4:2:0"))
    assert _psnr(rgb, sub) < _psnr(rgb, full)


def test_jpeg_quality_and_subsampling_are_recovered_from_the_file(tmp_path):
    from vlcsim.compare import jpeg_quality

    img = np.full((32, 32, 3), 100, np.uint8)
    for q, sub in [(95, "4:2:0"), (80, "4:4:4"), (40, "4:2:2")]:
        path = isp.write_jpeg(tmp_path / f"q{q}.jpg", img, quality=q, subsampling=sub)
        assert jpeg_quality(path) == {"quality": q, "subsampling": sub, "table_error": 0.0}


def test_raw_png_and_sidecar_round_trip(tmp_path):
    rng = np.random.default_rng(4)
    raw = rng.integers(0, 1024, (12, 16)).astype(np.uint16)
    path = isp.write_raw(tmp_path / "f.png", raw, black_level_dn=64, white_level_dn=1023,
                         bayer_pattern="GRBG", metadata={"camera": "lumia1020", "iso": 100})
    back, side = isp.read_raw(path)
    np.testing.assert_array_equal(back, raw)
    assert side["cfa_pattern"] == "GRBG" and side["black_level_dn"] == 64 and side["iso"] == 100
    with pytest.raises(ParameterError, match="bayer_pattern"):
        isp.write_raw(tmp_path / "g.png", raw, black_level_dn=64, white_level_dn=1023)
    assert not (tmp_path / "g.png").exists() and not (tmp_path / "g.json").exists()


def test_settings_reject_bad_values():
    with pytest.raises(ParameterError, match="wb_gains"):
        isp.IspSettings(wb_gains=(1, 0, 1))
    with pytest.raises(ParameterError, match="chroma_subsampling"):
        isp.IspSettings(chroma_subsampling="4:1:1")
    with pytest.raises(ParameterError, match="dither"):
        isp.IspSettings(dither="tpdf")
    with pytest.raises(ParameterError, match="isp"):
        isp.get_isp("nokia")


def test_lumia1020_dark_frame_matches_the_photos_dark_patch():
    """A dark frame of the lumia1020 sensor through its ISP has the photos' dark floor
    (real: gray 1.02 ± 0.23 codes, green-tinted: G above R and B)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import to_gray
    from vlcsim.sensor import apply_sensor

    cam = get_preset("lumia1020").cropped(256, 256)
    out = apply_sensor(np.zeros((256, 256, 3), np.float32), camera=cam, exposure_s=60e-6,
                       bayer=True, output="raw", seed=1)
    s = isp.get_isp("lumia1020")
    _, img = isp.phone_jpeg(out.raw_dn, settings=s, black_level_dn=out.black_level_dn,
                            white_level_dn=out.white_level_dn, bayer_pattern=cam.bayer_pattern)
    gray = to_gray(img)
    assert gray.mean() == pytest.approx(1.02, abs=0.25)
    assert 0.1 < gray.std() < 0.45
    mean = img.reshape(-1, 3).mean(0)
    assert mean[1] > mean[0] and mean[1] > mean[2]


def _lumia1020_dark_std(gain: float) -> float:
    """Gray std (codes) of a seeded 256×256 lumia1020 dark frame (60 µs, base ISO) through the
    lumia1020 ISP at ``exposure_gain`` ``gain`` and its JPEG, as ``compare_real.py`` measures it."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import to_gray
    from vlcsim.sensor import apply_sensor

    cam = get_preset("lumia1020").cropped(256, 256)
    out = apply_sensor(np.zeros((256, 256, 3), np.float32), camera=cam, exposure_s=60e-6,
                       bayer=True, output="raw", seed=1)
    s = replace(isp.get_isp("lumia1020"), exposure_gain=gain)
    _, img = isp.phone_jpeg(out.raw_dn, settings=s, black_level_dn=out.black_level_dn,
                            white_level_dn=out.white_level_dn, bayer_pattern=cam.bayer_pattern)
    return float(to_gray(img).std())


def test_lumia1020_dark_std_is_continuous_in_the_digital_gain():
    """Issue 21: undithered, the integer raw DN near black map to a few codes and one of them
    crossing a half code made the dark std jump (0.03 / 0.28 / 0.55 codes at 14.5 / 14.75 / 15.5).
    With the dither, ±2 % of gain moves it by under 10 %."""
    gain = isp.get_isp("lumia1020").exposure_gain
    ref = _lumia1020_dark_std(gain)
    assert ref > 0.1
    for factor in (0.98, 1.02):
        assert _lumia1020_dark_std(gain * factor) / ref == pytest.approx(1.0, abs=0.10)


@pytest.mark.parametrize("level", [0.0, 0.3, 7.5, 40.02, 254.8, 255.0])
def test_rpdf_dither_makes_the_mean_code_the_value_before_rounding(level):
    """Rectangular dither of one code: E[code] = y and var = frac(y)·(1 − frac(y)); black and
    full scale are left exact."""
    raw = np.full((128, 128, 3), level, np.float32)
    s = isp.IspSettings(tone=isp.ToneCurve(1.0, 1.0, None), dither="rpdf")
    out = isp.develop(raw, settings=s, black_level_dn=0, white_level_dn=255).astype(float)
    frac = level - np.floor(level)
    n = out.size
    assert out.mean() == pytest.approx(level, abs=4 * np.sqrt(frac * (1 - frac) / n) + 1e-9)
    assert out.var() == pytest.approx(frac * (1 - frac), abs=0.01)
    again = isp.develop(raw, settings=s, black_level_dn=0, white_level_dn=255)
    np.testing.assert_array_equal(out, again)  # reproducible: seeded from the raw data
    other = isp.develop(raw, settings=s, black_level_dn=0, white_level_dn=255, dither_seed=7)
    assert other.mean() == pytest.approx(level, abs=4 * np.sqrt(frac * (1 - frac) / n) + 1e-9)


def test_a_noisy_frame_that_outgrows_pillows_buffer_still_encodes():
    """Uniform noise at quality 94 compresses to over a byte per pixel (and 64 KiB), which Pillow's
    optimized encoder cannot hold; the standard tables give the same decoded pixels."""
    from PIL import Image

    from vlcsim.isp import decode_jpeg, encode_jpeg

    noise = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    data = encode_jpeg(noise, quality=94, subsampling="4:4:4")
    assert len(data) > noise.shape[0] * noise.shape[1]
    plain = io.BytesIO()
    Image.fromarray(noise).save(plain, format="JPEG", quality=94, subsampling=0)
    assert np.array_equal(decode_jpeg(data), decode_jpeg(plain.getvalue()))
