"""Spectral option (host side): camera channel responses to an LED spectrum → raw RGB weights.

A camera channel ``c`` with spectral sensitivity ``s_c(λ)`` (relative electrons per photon; the
colour-science datasets ``colour.MSDS_CAMERA_SENSITIVITIES``) sees an emitter of spectral
radiance ``L(λ)`` (W·sr⁻¹·m⁻²·nm⁻¹) as ``∫ L(λ)·λ/(h·c₀)·s_c(λ) dλ`` photo-electron-weighted
photons. :func:`channel_response` integrates that on the sensitivities' wavelength grid
(colour-science aligns and interpolates the SPD); :func:`raw_rgb_weights` normalizes it, which
is the RGB radiance to give an LED in an RGB render so the sensor model's per-channel QE and
photon energy reproduce the spectral result (:func:`equivalent_rgb_radiance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate
from scipy import constants

from vlcsim.camera import CHANNEL_WAVELENGTHS_M
from vlcsim.errors import ParameterError

DEFAULT_CAMERA = "Nikon 5100 (NPL)"
DEFAULT_LED = "Phosphor LED YAG"


def camera_sensitivities(name: str = DEFAULT_CAMERA):
    """A colour-science camera sensitivity dataset (``MultiSpectralDistributions``, R, G, B)."""
    import colour

    if name not in colour.MSDS_CAMERA_SENSITIVITIES:
        raise ParameterError("camera_sensitivities", name,
                             "one of " + ", ".join(sorted(colour.MSDS_CAMERA_SENSITIVITIES)))
    return colour.MSDS_CAMERA_SENSITIVITIES[name]


def led_spd(name: str = DEFAULT_LED):
    """A colour-science light-source SPD (default: a phosphor-converted white LED, YAG)."""
    import colour

    if name not in colour.SDS_LIGHT_SOURCES:
        raise ParameterError("led_spd", name, "a key of colour.SDS_LIGHT_SOURCES")
    return colour.SDS_LIGHT_SOURCES[name]


def channel_response(spd, sensitivities) -> np.ndarray:
    """``∫ L(λ)·λ/(h·c₀)·s_c(λ) dλ`` per channel (3,), on the sensitivities' grid (trapezoid).

    ``spd`` is a colour-science ``SpectralDistribution`` of spectral radiance
    (W·sr⁻¹·m⁻²·nm⁻¹): the result is photons·s⁻¹·sr⁻¹·m⁻² weighted by each channel's relative
    sensitivity.
    """
    wl = np.asarray(sensitivities.wavelengths, dtype=np.float64)
    spd = spd.copy().align(sensitivities.shape)
    radiance = np.asarray(spd.values, dtype=np.float64)
    sens = np.asarray(sensitivities.values, dtype=np.float64)  # (n, 3)
    photons = radiance * wl * 1e-9 / (constants.h * constants.c)
    return scipy.integrate.trapezoid(photons[:, None] * sens, wl, axis=0)


def raw_rgb_weights(spd, sensitivities) -> np.ndarray:
    """Channel responses normalized to sum to 1 (the LED's raw RGB colour on that camera)."""
    r = channel_response(spd, sensitivities)
    return r / r.sum()


def equivalent_rgb_radiance(spd, sensitivities, *, quantum_efficiency,
                            wavelengths_m=None) -> np.ndarray:
    """RGB radiance (W·sr⁻¹·m⁻² per channel) that gives the sensor model the spectral electrons.

    The sensor model turns channel radiance ``L_c`` into electrons ∝ ``L_c·λ_c·QE_c``
    (:mod:`vlcsim.sensor`); the spectral camera gives ∝ ``channel_response``. Equating them with
    the sensitivities scaled so their peak is the preset's QE gives ``L_c``.
    """
    lam = np.asarray(CHANNEL_WAVELENGTHS_M if wavelengths_m is None else wavelengths_m)
    qe = np.asarray(quantum_efficiency, dtype=np.float64)
    sens = np.asarray(sensitivities.values, dtype=np.float64)
    electrons = channel_response(spd, sensitivities) * qe / sens.max(axis=0)
    return electrons * constants.h * constants.c / (lam * qe)


@dataclass(frozen=True)
class SpectralCamera:
    """Spectral rendering setup: camera channel sensitivities and the LEDs' spectrum.

    Used by :func:`vlcsim.scene.load_scene` in a spectral Mitsuba variant. The film is Mitsuba's
    ``specfilm``, whose channel ``c`` integrates ``∫ L(λ)·s_c(λ) dλ`` with
    ``s_c(λ) = (λ/λ_c)·sens_c(λ)/max(sens_c)``: each rendered channel is the RGB radiance
    :func:`equivalent_rgb_radiance` defines, so the sensor model's per-channel QE and photon
    energy give the spectral camera's electrons. Each LED's declared radiance ``V`` (W·sr⁻¹·m⁻²
    per channel) keeps its meaning: the LED's SPD is scaled so the mean of its three rendered
    channels is the mean of ``V`` — what an RGB render of the LED reads (:meth:`led_spectrum`).
    """

    camera_sensitivities: str = DEFAULT_CAMERA
    led_spd: str = DEFAULT_LED

    def __post_init__(self):
        camera_sensitivities(self.camera_sensitivities)
        led_spd(self.led_spd)

    def film_channels(self) -> dict:
        """``{"R"|"G"|"B": [(λ_nm, s_c), …]}`` for ``specfilm``."""
        sens = camera_sensitivities(self.camera_sensitivities)
        wl = np.asarray(sens.wavelengths, dtype=np.float64)
        values = np.asarray(sens.values, dtype=np.float64)
        lam_c = np.asarray(CHANNEL_WAVELENGTHS_M) * 1e9
        return {name: list(zip(wl.tolist(), (wl / lam_c[c] * values[:, c]
                                             / values[:, c].max()).tolist(), strict=True))
                for c, name in enumerate("RGB")}

    def channel_radiance(self, level: float) -> np.ndarray:
        """Raw-camera RGB radiance (3,) of an LED declared at ``level`` (W·sr⁻¹·m⁻²): its mean
        is ``level``, its ratios those of the LED's SPD seen by the camera."""
        unit = self.unit_response()
        return unit * (level / unit.mean())

    def led_spectrum(self, level: float) -> list:
        """``[(λ_nm, L_λ), …]`` (W·sr⁻¹·m⁻²·nm⁻¹): the LED's SPD scaled so that the film's three
        channels ``∫ L_λ·s_c dλ`` average to ``level``, the declared radiance's channel mean."""
        spd = self.spd()
        values = np.asarray(spd.values, dtype=np.float64) * (level / self.unit_response().mean())
        return list(zip(np.asarray(spd.wavelengths, dtype=np.float64).tolist(), values.tolist(),
                        strict=True))

    def spd(self):
        """The LED's SPD with negative samples (measurement noise) set to 0."""
        spd = led_spd(self.led_spd).copy()
        spd.values = np.clip(np.asarray(spd.values, dtype=np.float64), 0.0, None)
        return spd

    def unit_response(self) -> np.ndarray:
        """The film's channels (3,) for the SPD as tabulated."""
        return equivalent_rgb_radiance(self.spd(),
                                       camera_sensitivities(self.camera_sensitivities),
                                       quantum_efficiency=(1.0, 1.0, 1.0))


def spectrum_string(pairs) -> str:
    """Mitsuba's XML form of a sampled spectrum: ``"λ1:v1, λ2:v2, …"``."""
    return ", ".join(f"{w:g}:{v:.9g}" for w, v in pairs)
