"""Spectral option: channel responses from colour-science sensitivities and an LED SPD."""

import colour
import numpy as np
import pytest
from scipy import constants

from vlcsim.camera import CHANNEL_WAVELENGTHS_M
from vlcsim.errors import ParameterError
from vlcsim.spectral import (
    SpectralCamera,
    camera_sensitivities,
    channel_response,
    equivalent_rgb_radiance,
    led_spd,
    raw_rgb_weights,
)


def _narrow(wavelength_nm, shape):
    values = np.where(np.asarray(shape.wavelengths) == wavelength_nm, 1.0, 0.0)
    return colour.SpectralDistribution(dict(zip(shape.wavelengths, values, strict=True)))


def test_narrow_line_reads_the_sensitivity_at_its_wavelength():
    sens = camera_sensitivities()
    sd = _narrow(550.0, sens.shape)
    r = channel_response(sd, sens)
    # trapezoid over a 5 nm grid: a one-sample spike of height 1 integrates to 5 nm
    expected = 5.0 * 550e-9 / (constants.h * constants.c) * sens[550.0]
    np.testing.assert_allclose(r, expected, rtol=1e-9)


def test_white_led_on_a_camera_is_green_heavy_and_normalized():
    w = raw_rgb_weights(led_spd(), camera_sensitivities())
    assert w.sum() == pytest.approx(1.0)
    assert w[1] > w[0] and w[1] > w[2]  # Bayer greens dominate a white LED's raw RGB
    # linear in the SPD: doubling it doubles the response, weights unchanged
    sd = led_spd().copy() * 2
    np.testing.assert_allclose(raw_rgb_weights(sd, camera_sensitivities()), w, rtol=1e-12)


@pytest.mark.parametrize("line_nm", [450.0, 540.0, 620.0])
def test_equivalent_rgb_radiance_of_a_spectral_line_from_first_principles(line_nm):
    """A line of radiance L0 at λ0 sends L0·λ0/(h·c) photons (per s·sr·m²); channel c turns a
    fraction QE_c·sens_c(λ0)/max(sens_c) of them into electrons. An RGB radiance L_c at λ_c gives
    L_c·λ_c/(h·c)·QE_c: the two agree when L_c = L0·(λ0/λ_c)·sens_c(λ0)/max(sens_c), for any QE."""
    sens = camera_sensitivities()
    line = _narrow(line_nm, sens.shape)
    l0 = sens.shape.interval  # a one-sample spike of height 1 integrates (trapezoid) to Δλ
    lam_nm = np.asarray(CHANNEL_WAVELENGTHS_M) * 1e9
    expected = l0 * (line_nm / lam_nm) * sens[line_nm] / sens.values.max(axis=0)
    for qe in ((0.45, 0.55, 0.45), (0.9, 0.1, 0.3)):
        rgb = equivalent_rgb_radiance(line, sens, quantum_efficiency=qe)
        np.testing.assert_allclose(rgb, expected, rtol=1e-9)


def test_led_spectrum_is_scaled_to_the_declared_channel_mean():
    """The film's channels ∫L(λ)·s_c(λ)dλ of the SPD made for a declared level V average to V."""
    camera = SpectralCamera()
    spectrum = np.array(camera.led_spectrum(300.0))
    channels = []
    for pairs in camera.film_channels().values():
        wl, response = np.array(pairs).T
        radiance = np.interp(wl, spectrum[:, 0], spectrum[:, 1], left=0.0, right=0.0)
        channels.append(np.sum(0.5 * (radiance[1:] * response[1:] + radiance[:-1] * response[:-1])
                               * np.diff(wl)))
    assert np.mean(channels) == pytest.approx(300.0, rel=1e-9)
    np.testing.assert_allclose(camera.channel_radiance(300.0), channels, rtol=1e-9)
    assert channels[1] > channels[0]  # a white LED is green-heavy in raw RGB


def test_unknown_names_are_refused():
    with pytest.raises(ParameterError):
        camera_sensitivities("Canon 5D")
    with pytest.raises(ParameterError):
        led_spd("candle")
