"""Synthetic rolling-shutter frames without a renderer, for tests and quick experiments.

Row ``r`` of a frame sees each LED at the exact mean of its waveform over the row's exposure
window ``[t0 + r·τ_row, t0 + r·τ_row + τ_exp]`` (:meth:`vlcsim.waveforms.Waveform.mean`), as the
renderer does; here the LEDs are flat discs on a background ``reflectance·(ambient + Σ lit)``,
in linear units with optional seeded Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import check_non_negative, check_positive
from vlcsim.waveforms import Waveform


@dataclass(frozen=True)
class DiscLed:
    """A directly visible LED: centre ``(x, y)`` px, radius px, waveform, peak level."""

    centre_px: tuple
    radius_px: float
    waveform: Waveform
    level: float = 1.0


def row_means(waveform: Waveform, camera: CameraPreset, *, exposure_s: float | None = None,
              t0_s: float = 0.0) -> np.ndarray:
    """The waveform's mean over each row's exposure window, float64 (rows,)."""
    w = camera.rolling_shutter(exposure_s=exposure_s, t0_s=t0_s).row_windows()
    return waveform.mean(w[:, 0], w[:, 1])


def band_frame(camera: CameraPreset, *, leds=(), exposure_s: float | None = None,
               t0_s: float = 0.0, ambient: float = 0.0, reflectance=None,
               wall_waveform: Waveform | None = None, wall_level: float = 0.0,
               noise_sigma: float = 0.0, seed: int = 0) -> np.ndarray:
    """A (height, width) float64 frame in the camera's sensor orientation.

    ``reflectance`` (H, W) multiplies the ambient light plus ``wall_level`` times the wall
    tag's row means (a tag seen by reflection, Eq. 3.7); the discs are added on top.
    """
    h, w = camera.height, camera.width
    ambient = check_non_negative("ambient", ambient)
    b = np.ones((h, w)) if reflectance is None else np.asarray(reflectance, dtype=np.float64)
    light = np.full(h, ambient)
    if wall_waveform is not None:
        light = light + wall_level * row_means(wall_waveform, camera, exposure_s=exposure_s,
                                               t0_s=t0_s)
    frame = b * light[:, None]
    yy, xx = np.mgrid[0:h, 0:w]
    for led in leds:
        check_positive("radius_px", led.radius_px, "px")
        inside = (xx - led.centre_px[0]) ** 2 + (yy - led.centre_px[1]) ** 2 <= led.radius_px ** 2
        m = row_means(led.waveform, camera, exposure_s=exposure_s, t0_s=t0_s)
        frame = np.where(inside, frame + led.level * m[:, None], frame)
    if noise_sigma > 0:
        frame = frame + np.random.default_rng(seed).normal(0.0, noise_sigma, frame.shape)
    return frame


def to_uint8(frame, *, white: float, gamma: float = 2.2) -> np.ndarray:
    """Clip to ``[0, white]``, gamma-encode and quantise to uint8 (a stand-in camera output)."""
    x = np.clip(np.asarray(frame, dtype=np.float64) / white, 0.0, 1.0)
    return np.round(255 * x ** (1 / gamma)).astype(np.uint8)
