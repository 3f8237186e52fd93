"""Lens optics against closed forms: PSF energy and width, Airy encircled energy, distortion against
cv2.projectPoints, blooming charge conservation, and the PSF-before-rows order."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
import scipy.special

from vlcsim import optics
from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError


def _moments(k: np.ndarray) -> tuple[float, float, float]:
    n = k.shape[0] // 2
    y, x = np.mgrid[-n:n + 1, -n:n + 1]
    return float(k.sum()), float((k * x).sum()), float((k * x * x).sum())


@pytest.mark.parametrize("sigma", [1.0, 1.7, 3.0])
def test_gaussian_psf_sums_to_one_with_variance_sigma2_plus_pixel(sigma):
    total, mean, var = _moments(optics.gaussian_psf(sigma))
    assert total == pytest.approx(1.0, abs=1e-12)
    assert mean == pytest.approx(0.0, abs=1e-12)
    # pixel integration adds the box's variance 1/12 (Sheppard), exact to exp(−2π²σ²)
    assert var == pytest.approx(sigma ** 2 + 1 / 12, rel=1e-4)


def test_defocus_disc_has_the_area_and_second_moment_of_a_uniform_disc():
    r = 6.0
    total, _, var = _moments(optics.defocus_psf(r))
    assert total == pytest.approx(1.0)
    # a uniform disc of radius R has E[x²] = R²/4; pixel integration adds 1/12
    assert var == pytest.approx(r ** 2 / 4 + 1 / 12, rel=0.01)


def test_airy_encircled_energy_follows_rayleigh():
    cam = get_preset("lumia1020")
    k = optics.airy_psf(f_number=8.0, wavelength_m=540e-9, pixel_pitch_m=cam.pixel_pitch_m, rings=8)
    assert k.sum() == pytest.approx(1.0)
    n = k.shape[0] // 2
    y, x = np.mgrid[-n:n + 1, -n:n + 1]
    scale = np.pi * cam.pixel_pitch_m / (540e-9 * 8.0)
    cut = scipy.special.jn_zeros(1, 8)[-1]
    kept = 1 - scipy.special.j0(cut) ** 2 - scipy.special.j1(cut) ** 2
    for zero in scipy.special.jn_zeros(1, 3):  # within the first three dark rings
        inside = k[np.hypot(x, y) * scale <= zero].sum() * kept
        closed = 1 - scipy.special.j0(zero) ** 2 - scipy.special.j1(zero) ** 2
        assert inside == pytest.approx(closed, abs=0.03)


def test_airy_kernel_keeps_the_rayleigh_encircled_energy_at_its_cut(monkeypatch):
    """Cut at the sixth dark ring (x = j₁,₆ = 19.616, the default), the kernel's own samples
    before renormalization hold 1 − J₀(x)² − J₁(x)² = 0.9676 of the Airy pattern's whole flux
    4π/s² (s = π·pitch/(λN), x per px; ∫₀^∞ J₁(x)²/x dx = 1/2), and the docstring says so."""
    cam = get_preset("lumia1020")
    seen = {}
    radial = optics._radial_kernel

    def spy(profile, radius_px, **kwargs):
        def recorded(r):
            seen.update(r=r, values=profile(r), radius_px=radius_px)
            return seen["values"]

        return radial(recorded, radius_px, **kwargs)

    monkeypatch.setattr(optics, "_radial_kernel", spy)
    k = optics.airy_psf(f_number=8.0, wavelength_m=540e-9, pixel_pitch_m=cam.pixel_pitch_m)
    scale = np.pi * cam.pixel_pitch_m / (540e-9 * 8.0)
    cut = scipy.special.jn_zeros(1, 6)[-1]
    assert seen["radius_px"] * scale == pytest.approx(cut, rel=1e-12)
    inside = seen["values"] * (seen["r"] <= seen["radius_px"])
    kept = inside.sum() * (k.size / seen["r"].size) / (4 * np.pi / scale**2)   # px² per sample
    closed = 1 - scipy.special.j0(cut) ** 2 - scipy.special.j1(cut) ** 2
    assert closed == pytest.approx(0.9676, abs=5e-5)
    assert kept == pytest.approx(closed, abs=1e-6)
    stated = re.search(r"\((0\.\d+) for six rings", optics.airy_psf.__doc__)
    assert float(stated.group(1)) == pytest.approx(kept, abs=5e-5)


def test_reflect_border_conserves_flux_constant_border_loses_exactly_the_spill():
    rng = np.random.default_rng(3)
    img = rng.random((48, 64, 3)).astype(np.float32)
    img[0, 0] = 50.0  # a bright corner: much light spills past the edge
    k = optics.combine(optics.gaussian_psf(2.0), optics.glare_psf(3.0, 12.0))
    out = optics.apply_psf(img, k, border="reflect")
    assert out.sum(dtype=np.float64) == pytest.approx(img.sum(dtype=np.float64), rel=1e-6)
    lost = img.sum(dtype=np.float64) - optics.apply_psf(img, k, border="constant").sum(dtype=np.float64)
    assert lost > 1.0
    assert lost == pytest.approx(optics.spilled_flux(img, k), rel=1e-4)


def test_point_source_spreads_into_the_kernel():
    img = np.zeros((41, 41), np.float32)
    img[20, 20] = 1.0
    k = optics.gaussian_psf(1.5)
    n = k.shape[0] // 2
    out = optics.apply_psf(img, k)
    np.testing.assert_allclose(out[20 - n:21 + n, 20 - n:21 + n], k, atol=1e-7)


def test_glare_tail_keeps_moffat_encircled_energy():
    r0, extent = 3.0, 40.0
    k = optics.glare_psf(r0, extent)
    n = k.shape[0] // 2
    y, x = np.mgrid[-n:n + 1, -n:n + 1]
    kept = 1 - 1 / np.sqrt(1 + (extent / r0) ** 2)
    r = 3 * r0
    inside = k[np.hypot(x, y) <= r].sum() * kept
    assert inside == pytest.approx(1 - 1 / np.sqrt(1 + (r / r0) ** 2), abs=0.01)


def test_distorted_image_puts_a_point_where_project_points_does():
    import cv2

    cam = replace(get_preset("generic640").scaled(160), distortion=(-0.25, 0.08, 0.002, -0.001, 0.0))
    # A point at normalized (x, y) = (0.45, −0.3): its ideal pinhole pixel, and its distorted one.
    p3 = np.array([[0.45, -0.3, 1.0]])
    ideal, _ = cv2.projectPoints(p3, np.zeros(3), np.zeros(3), cam.camera_matrix, np.zeros(5))
    real, _ = cv2.projectPoints(p3, np.zeros(3), np.zeros(3), cam.camera_matrix,
                                np.asarray(cam.distortion))
    (u, v), (ud, vd) = ideal.ravel(), real.ravel()
    assert np.hypot(u - ud, v - vd) > 2  # the distortion moves it visibly
    yy, xx = np.mgrid[0:cam.height, 0:cam.width]
    spot = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 1.2 ** 2)).astype(np.float32)
    out = optics.distort_image(spot, cam)
    w = out / out.sum()
    assert float((w * xx).sum()) == pytest.approx(ud, abs=0.1)
    assert float((w * yy).sum()) == pytest.approx(vd, abs=0.1)
    # A coarse map (every 8 px, bicubic) agrees with the exact one to a hundredth of a pixel.
    fine, coarse = optics.distortion_map(cam), optics.distortion_map(cam, step_px=8)
    assert np.max(np.abs(fine[0] - coarse[0])) < 0.01 and np.max(np.abs(fine[1] - coarse[1])) < 0.01


def test_bloom_conserves_charge_and_fills_the_column_around_the_spot():
    e = np.zeros((30, 4))
    e[15, 1] = 10_000.0
    e[0, 2] = 5_000.0  # at the top edge: half of its excess leaves the sensor
    out, lost = optics.bloom_columns(e, full_well_e=1000.0)
    assert out.max() <= 1000.0 + 1e-6
    assert out.sum() + lost == pytest.approx(e.sum())
    assert lost == pytest.approx(2000.0)  # (5000 − 1000)/2 spilled upwards off the edge
    # 9000 e⁻ excess, 4500 each way: 4 full wells and a half on each side of the spot
    np.testing.assert_allclose(out[11:20, 1], 1000.0)
    assert out[10, 1] == pytest.approx(500.0) and out[20, 1] == pytest.approx(500.0)
    assert out[:10, 1].sum() == 0 and out[21:, 1].sum() == 0 and out[:, 0].sum() == 0
    np.testing.assert_allclose(out[:3, 2], 1000.0)  # the edge pixel's downward half: 2 pixels


def test_lens_rejects_bad_parameters():
    with pytest.raises(ParameterError, match="glare_fraction"):
        optics.Lens(glare_fraction=1.0)
    with pytest.raises(ParameterError, match="sigma_px"):
        optics.Lens(sigma_px=-1)


def test_blurring_each_basis_image_is_exact_and_blurring_the_frame_is_not():
    """Basis order is exact; blurring a composed banded frame mixes neighbouring rows' windows."""
    h, w = 96, 96
    yy, xx = np.mgrid[0:h, 0:w]
    basis = (np.hypot(xx - 48, yy - 48) < 30).astype(np.float32)
    rows = np.arange(h)
    m = (np.floor(rows / 6) % 2).astype(np.float32)  # a sharp 12-row square wave of row means
    k = optics.gaussian_psf(1.0)
    exact = optics.apply_psf(basis, k) * m[:, None]
    frame = optics.apply_psf(basis * m[:, None], k)
    # A constant modulation commutes with the blur: both orders agree.
    np.testing.assert_allclose(optics.apply_psf(basis * 0.7, k), optics.apply_psf(basis, k) * 0.7,
                               rtol=1e-6, atol=1e-7)
    err = np.abs(frame - exact)[20:76, 30:66].max()
    assert err > 0.05  # the blurred frame leaks bright rows into dark ones
