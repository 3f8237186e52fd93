"""Spectral option: channel responses from colour-science sensitivities and an LED SPD."""

import colour
import numpy as np
import pytest
from scipy import constants

from vlcsim.camera import CHANNEL_WAVELENGTHS_M
from vlcsim.errors import ParameterError
from vlcsim.spectral import (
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


def test_equivalent_rgb_radiance_reproduces_spectral_electrons():
    sens, sd = camera_sensitivities(), led_spd()
    qe = (0.45, 0.55, 0.45)
    rgb = equivalent_rgb_radiance(sd, sens, quantum_efficiency=qe)
    lam = np.asarray(CHANNEL_WAVELENGTHS_M)
    electrons_rgb = rgb * lam / (constants.h * constants.c) * np.asarray(qe)
    electrons_spec = channel_response(sd, sens) * np.asarray(qe) / sens.values.max(axis=0)
    np.testing.assert_allclose(electrons_rgb, electrons_spec, rtol=1e-12)


def test_unknown_names_are_refused():
    with pytest.raises(ParameterError):
        camera_sensitivities("Canon 5D")
    with pytest.raises(ParameterError):
        led_spd("candle")
