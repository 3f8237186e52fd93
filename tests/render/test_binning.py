"""Rows of reduced-size presets average their native sub-rows' staggered windows."""

import numpy as np
import pytest

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError
from vlcsim.render import render, row_means, timing_for
from vlcsim.render.binning import binned_means, sub_rows
from vlcsim.scene import load_scene
from vlcsim.waveforms import Constant, Sine, Square

EXPOSURE_S = 1 / 8000
NATIVE = get_preset("generic640")  # 640×480, τ_row = 69.4 µs
BINNED = NATIVE.scaled(160)  # 160×120: 4 sub-rows per row, τ_row = 278 µs (Nyquist 1.8 kHz)
F_HZ = 1200.0  # 1/3 cycle per binned row: the 4 sub-rows span a third of a period


def test_sub_rows_come_from_the_registry_preset_of_the_same_name():
    assert sub_rows(BINNED) == pytest.approx(4.0, rel=1e-12)
    assert sub_rows(get_preset("iphone6").scaled(160)) == pytest.approx(2448 / 120, rel=1e-12)
    assert sub_rows(NATIVE) == 1.0 and sub_rows(get_preset("iphone6").cropped(64, 48)) == 1.0
    custom = CameraPreset(name="not_registered", width=16, height=12, fx_px=10, fy_px=10,
                          cx_px=7.5, cy_px=5.5, row_time_s=1e-4, exposure_s=1e-4)
    assert sub_rows(custom) == 1.0


def sine_closed_form(timing, bins, f_hz, phase_rad):
    """½ + ½·sinc(ωT/2)·D_b(ωτ_sub)·sin(ω(t_r + T/2 + (b−1)τ_sub/2) + φ), D_b the Dirichlet kernel
    sin(bx/2)/(b·sin(x/2)): the mean of b window means of ½(1 + sin(ωt + φ)) τ_sub apart."""
    w, t_exp = 2 * np.pi * f_hz, timing.exposure_s
    tau_sub = timing.row_time_s / bins
    t_r = timing.t0_s + np.arange(timing.rows) * timing.row_time_s
    sinc = np.sin(w * t_exp / 2) / (w * t_exp / 2)
    dirichlet = np.sin(bins * w * tau_sub / 2) / (bins * np.sin(w * tau_sub / 2))
    return 0.5 + 0.5 * sinc * dirichlet * np.sin(w * (t_r + t_exp / 2 + (bins - 1) * tau_sub / 2)
                                                 + phase_rad)


def test_binned_sine_is_the_dirichlet_closed_form():
    timing = timing_for(BINNED, exposure_s=EXPOSURE_S, t0_s=0.0123)
    got = binned_means(Sine(F_HZ, phase_rad=0.7), timing, sub_rows(BINNED))
    np.testing.assert_allclose(got, sine_closed_form(timing, 4, F_HZ, 0.7), rtol=0, atol=1e-12)
    one = binned_means(Sine(F_HZ, phase_rad=0.7), timing, 1.0)
    np.testing.assert_allclose(one, sine_closed_form(timing, 1, F_HZ, 0.7), rtol=0, atol=1e-12)
    # Binning lowers the band amplitude by D_4(2π/12) = 0.837 against one window per row.
    assert np.std(got) / np.std(one) == pytest.approx(0.8365, abs=2e-3)  # 40 whole cycles


def test_fractional_sub_rows_weight_the_partly_covered_rows_by_their_overlap():
    cam = get_preset("iphone6").scaled(160)  # 20.4 sub-rows per row
    timing = timing_for(cam, exposure_s=EXPOSURE_S, t0_s=0.5)
    wave = Square(700.0, duty=0.3, phase_rad=1.1)
    bins = sub_rows(cam)
    tau_sub = timing.row_time_s / bins
    expected = np.empty(timing.rows)
    for r in range(timing.rows):
        lo, hi = r * bins, (r + 1) * bins
        n = np.arange(int(np.floor(lo)), int(np.ceil(hi)))
        overlap = np.minimum(n + 1, hi) - np.maximum(n, lo)
        start = timing.t0_s + n * tau_sub
        expected[r] = np.sum(overlap * wave.mean(start, start + EXPOSURE_S)) / bins
    np.testing.assert_allclose(binned_means(wave, timing, bins), expected, rtol=0, atol=1e-12)


def profile_contrast(mod, const, rows_per_row, row_time_s):
    """Per-row ratio Σmod/Σconst (green) over bins of ``rows_per_row`` rows, and the contrast
    amplitude/offset of its least-squares sinusoid at F_HZ."""
    def binned(img):
        g = img[..., 1].astype(np.float64)
        return g.reshape(-1, rows_per_row, g.shape[1]).sum(axis=(1, 2))

    ratio = binned(mod) / binned(const)
    phase = 2 * np.pi * F_HZ * row_time_s * np.arange(ratio.size)
    design = np.stack([np.ones_like(phase), np.cos(phase), np.sin(phase)], axis=1)
    c, a, b = np.linalg.lstsq(design, ratio, rcond=None)[0]
    return ratio, float(np.hypot(a, b) / c)


def test_scaled_preset_render_equals_the_native_render_binned():
    """wall_plain, a 1.2 kHz sine: the 160×120 preset renders the bands of the 640×480 native
    render binned 4×4 (same profile and contrast within Monte Carlo noise, both the closed form);
    the binned video mode (one window per row) overstates the contrast."""
    wave = {"tag": Sine(F_HZ, phase_rad=0.4)}
    kw = {"exposure_s": EXPOSURE_S, "spp": 2}

    def pair(scene, **extra):
        return (render(scene, seed=1, waveforms=wave, **kw, **extra).radiance,
                render(scene, seed=1, waveforms={"tag": Constant()}, **kw, **extra).radiance)

    native = load_scene("wall_plain", camera=NATIVE, spp=2)
    binned = load_scene("wall_plain", camera=BINNED, spp=2)
    tau = BINNED.row_time_s
    p_native, c_native = profile_contrast(*pair(native), 4, tau)
    p_binned, c_binned = profile_contrast(*pair(binned), 1, tau)
    p_video, c_video = profile_contrast(*pair(binned, row_binning="video"), 1, tau)
    expected = sine_closed_form(timing_for(BINNED, exposure_s=EXPOSURE_S), 4, F_HZ, 0.4)
    sinc = np.sin(np.pi * F_HZ * EXPOSURE_S) / (np.pi * F_HZ * EXPOSURE_S)
    dirichlet = np.sin(np.pi / 3) / (4 * np.sin(np.pi / 12))
    assert np.max(np.abs(p_native - expected)) < 0.01
    assert np.max(np.abs(p_binned - p_native)) < 0.01
    assert c_binned == pytest.approx(c_native, abs=0.01)
    assert c_native == pytest.approx(sinc * dirichlet, abs=0.01)
    assert c_video == pytest.approx(sinc, abs=0.01) and c_video - c_native > 0.1
    assert np.max(np.abs(p_video - p_native)) > 0.1


def test_row_means_follow_the_row_binning_mode():
    scene = load_scene("wall_plain", camera=BINNED, spp=1)
    timing = timing_for(BINNED, exposure_s=EXPOSURE_S)
    wave = {"tag": Square(900.0)}
    windows = timing.row_windows()
    video = row_means(scene, timing, wave, row_binning="video")["tag"]
    np.testing.assert_array_equal(video, Square(900.0).mean(windows[:, 0], windows[:, 1]))
    sub = row_means(scene, timing, wave)["tag"]
    np.testing.assert_array_equal(sub, binned_means(Square(900.0), timing, sub_rows(BINNED)))
    assert np.max(np.abs(sub - video)) > 0.05
    with pytest.raises(ParameterError, match="^row_binning="):
        row_means(scene, timing, wave, row_binning="skip")
