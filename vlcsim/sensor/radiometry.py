"""Radiometry: radiance → radiant exposure → photons → photo-electrons, and the lens fall-off.

The one place where the unit conversion is defined (``docs/sensor.md`` repeats it). The
renderer's output is Mitsuba radiance: each RGB channel ``c`` of a pixel is the radiance ``L_c``
(W·sr⁻¹·m⁻²) carried by that channel's band, averaged over the row's exposure window (the
scene's emitter values are read in that unit). The lens turns it into sensor-plane irradiance
and, over the exposure time ``t``, into radiant exposure (thesis Eq. 2.2–2.3)::

    H_c = q · L_c · t / N²            (J·m⁻²)
    q   = (π/4) · T · v(θ) · cos⁴θ

with the f-number ``N``, lens transmittance ``T``, the optical vignetting ``v(θ)`` (1 on axis,
``vignetting_corner`` at the image corner, quadratic in the image radius) and the natural
fall-off ``cos⁴θ``, where θ is the angle between the pixel's ray and the optical axis from the
pinhole intrinsics: ``tan²θ = ((u − cx)/fx)² + ((v − cy)/fy)²`` at pixel centre (u, v). The mean
number of photons a pixel of area ``A = pixel_pitch_m²`` collects, and of photo-electrons::

    n_photons,c = H_c · A · λ_c / (h · c₀)      n_e,c = QE_c · n_photons,c

with one representative wavelength per channel, :data:`vlcsim.camera.CHANNEL_WAVELENGTHS_M`
(R 610 nm, G 540 nm, B 465 nm; photon energies 2.03, 2.30, 2.67 eV) and the preset's
band-averaged quantum efficiency ``QE_c``. A single-channel (H×W) radiance is a monochrome
sensor with the green channel's wavelength and QE.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import constants

from vlcsim.camera import CHANNEL_WAVELENGTHS_M, CameraPreset
from vlcsim.errors import ParameterError, check_positive

#: Channel of a monochrome (H×W) image: the green channel's wavelength and QE.
GREEN = 1


def lens_falloff(camera: CameraPreset) -> np.ndarray:
    """Relative illumination ``v(θ)·cos⁴θ`` per pixel (H×W float32, 1 on the optical axis)."""
    u = (np.arange(camera.width, dtype=np.float64) - camera.cx_px) / camera.fx_px
    v = (np.arange(camera.height, dtype=np.float64) - camera.cy_px) / camera.fy_px
    tan2 = v[:, None] ** 2 + u[None, :] ** 2
    cos4 = 1.0 / (1.0 + tan2) ** 2
    corner = (0.5 * camera.width / camera.fx_px) ** 2 + (0.5 * camera.height / camera.fy_px) ** 2
    vignetting = 1.0 - (1.0 - camera.vignetting_corner) * tan2 / corner
    return (cos4 * np.clip(vignetting, 0.0, 1.0)).astype(np.float32)


@functools.lru_cache(maxsize=8)
def cached_lens_falloff(camera: CameraPreset) -> np.ndarray:
    """:func:`lens_falloff`, computed once per camera (read-only)."""
    f = lens_falloff(camera)
    f.setflags(write=False)
    return f


def photons_per_radiance(camera: CameraPreset, exposure_s: float) -> np.ndarray:
    """On-axis photons per pixel per unit radiance, per R, G, B channel (photons/(W·sr⁻¹·m⁻²)).

    ``(π/4)·T·t/N² · A · λ_c/(h·c₀)``; multiply by :func:`lens_falloff` off axis.
    """
    exposure_s = check_positive("exposure_s", exposure_s, "s")
    geometry = (np.pi / 4) * camera.lens_transmittance * exposure_s / camera.f_number ** 2
    energy_j = constants.h * constants.c / np.asarray(CHANNEL_WAVELENGTHS_M)
    return geometry * camera.pixel_area_m2 / energy_j


def radiance_to_photons(radiance, *, camera: CameraPreset, exposure_s: float,
                        falloff: bool = True) -> np.ndarray:
    """Mean photons per pixel (float32, same shape as ``radiance``: H×W×3 RGB or H×W mono).

    ``falloff=False`` drops ``v(θ)·cos⁴θ`` (a flat field stays flat).
    """
    radiance = check_image("radiance", radiance, camera)
    check_values("radiance", radiance)
    scale = photons_per_radiance(camera, exposure_s).astype(np.float32)
    photons = radiance * (scale if radiance.ndim == 3 else scale[GREEN])
    if falloff:
        f = cached_lens_falloff(camera)
        photons *= f[..., None] if photons.ndim == 3 else f
    return photons


def check_image(name: str, a, camera: CameraPreset, origin_px: tuple | None = None) -> np.ndarray:
    """``a`` as float32 H×W or H×W×3 of the camera's size (an H×W×1 becomes H×W), or a window
    of the sensor that starts at pixel (row, column) ``origin_px`` and fits inside it."""
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise ParameterError(name, f"array of shape {a.shape}", "H×W or H×W×3")
    if origin_px is not None:
        rows, cols = camera.height - origin_px[0], camera.width - origin_px[1]
        if not (1 <= a.shape[0] <= rows and 1 <= a.shape[1] <= cols):
            raise ParameterError(name, f"array of shape {a.shape}",
                                 f"a window of at most {rows}×{cols} pixels from origin_px "
                                 f"{tuple(origin_px)} (camera '{camera.name}')")
    elif a.shape[:2] != (camera.height, camera.width):
        raise ParameterError(name, f"array of shape {a.shape}",
                             f"{camera.height}×{camera.width} (camera '{camera.name}'; use "
                             "camera.scaled(width, height))")
    return a


def check_values(name: str, a: np.ndarray) -> None:
    """Finite and >= 0, checked with two reductions (no temporary arrays)."""
    lo, hi = a.min(), a.max()
    if not (lo >= 0 and np.isfinite(hi)):
        raise ParameterError(name, f"values in [{lo}, {hi}]", "finite values >= 0")
