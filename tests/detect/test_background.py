"""Background removal (Eq. 3.7–3.9), ECC alignment, row profiles and detrending."""

import numpy as np
import pytest
import scipy.ndimage

from vlcsim.detect.background import (
    align_ecc,
    average_frames,
    detrend,
    profile,
    remove_background,
    to_gray,
)
from vlcsim.errors import ParameterError


def _texture(shape, seed=0, sigma=3.0):
    rng = np.random.default_rng(seed)
    t = scipy.ndimage.gaussian_filter(rng.random(shape), sigma)
    return 0.2 + (t - t.min()) / np.ptp(t)


def test_division_and_log_recover_the_modulated_light_exactly():
    h, w = 120, 90
    b = _texture((h, w))
    rows = np.arange(h)
    s = 0.5 + 0.5 * np.sign(np.sin(2 * np.pi * rows / 17.0))
    rho, rho0 = 0.3, 2.0
    frame = b * (rho + s)[:, None]  # Eq. 3.7
    background = b * rho0  # Eq. 3.8
    ratio = profile(remove_background(frame, background, method="division"))
    np.testing.assert_allclose(ratio, (rho + s) / rho0, rtol=1e-12)  # Eq. 3.9
    logp = profile(remove_background(frame, background, method="log"))
    np.testing.assert_allclose(logp, np.log((rho + s) / rho0), rtol=1e-12, atol=1e-12)
    # Subtraction leaves the reflectance in: its profile is not the light's shape.
    diff = remove_background(frame, background * (rho + 0.5) / rho0, method="subtraction")
    assert np.std(diff / (rho + s)[:, None], axis=1).mean() > 0.05


def test_profile_along_either_axis_and_with_a_mask():
    img = np.arange(12.0).reshape(3, 4)
    np.testing.assert_allclose(profile(img, readout_axis=0), img.mean(axis=1))
    np.testing.assert_allclose(profile(img, readout_axis=1), img.mean(axis=0))
    mask = np.array([[0, 0, 0, 0], [1, 1, 0, 0], [0, 1, 1, 1]], bool)
    np.testing.assert_allclose(profile(img, mask=mask), [4.5, 10.0])  # empty first row dropped


def test_detrend_removes_the_polynomial_and_keeps_the_tone():
    x = np.arange(400)
    tone = np.cos(2 * np.pi * 0.05 * x)
    trend = 3.0 + 2e-3 * x - 1e-5 * x ** 2 + 2e-8 * x ** 3
    np.testing.assert_allclose(detrend(trend, degree=3), 0.0, atol=1e-9)
    out = detrend(trend + tone, degree=3)
    assert np.max(np.abs(out - tone)) < 0.05  # 20 whole cycles: nearly orthogonal to a cubic


def test_highpass_removes_slow_variation_along_the_readout_axis():
    h = 256
    rows = np.arange(h)
    slow = np.cos(2 * np.pi * rows / 200.0)[:, None] * np.ones((1, 8))
    fast = np.cos(2 * np.pi * rows / 8.0)[:, None] * np.ones((1, 8))
    out = remove_background(slow + fast, method="highpass", highpass_sigma_rows=6.0)
    core = slice(40, -40)
    assert np.std(out[core] - fast[core]) < 0.1 * np.std(slow)


def test_ecc_alignment_recovers_a_shift():
    ref = _texture((120, 160), seed=4, sigma=4.0)
    shift = (2.5, -3.25)  # rows, columns
    moved = scipy.ndimage.shift(ref, shift, order=3, mode="nearest")
    aligned, warp = align_ecc(moved, ref, motion="translation")
    assert warp[1, 2] == pytest.approx(shift[0], abs=0.05)
    assert warp[0, 2] == pytest.approx(shift[1], abs=0.05)
    core = (slice(10, -10), slice(10, -10))
    assert np.max(np.abs(aligned[core] - ref[core])) < 0.02


def test_gray_and_average():
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 1] = 100
    assert to_gray(rgb)[0, 0] == pytest.approx(0.587 * 100, abs=0.6)
    frames = [np.full((4, 5), v, np.float32) for v in (1.0, 2.0, 6.0)]
    np.testing.assert_allclose(average_frames(frames), 3.0)
    with pytest.raises(ParameterError, match="background"):
        remove_background(np.ones((4, 5)), None, method="division")
    with pytest.raises(ParameterError, match="background_method"):
        remove_background(np.ones((4, 5)), method="magic")
