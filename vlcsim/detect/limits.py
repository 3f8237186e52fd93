"""Frequency limits and capacity of a rolling-shutter camera (thesis §3.2, §3.4).

For a camera, an exposure, a window and a profile length N (rows):

- ``f_min`` = max(flicker limit (200 Hz), 1/τ_frame (one period per frame), one main-lobe width
  above DC ``main_lobe_bins/(N·τ_row)``);
- ``f_max`` = min(row Nyquist ``1/(2τ_row)`` less half a main lobe, the exposure limit): the row
  integrates the tag over τ_exp, a box filter, so the fundamental's amplitude is multiplied by
  ``|sinc(f·τ_exp)|`` (``sin(πfτ)/(πfτ)``), whose envelope ``1/(πfτ_exp)`` falls below
  ``−max_attenuation_db`` above ``f = 10^(max_attenuation_db/20)/(π·τ_exp)``;
- the channel spacing is the window's main-lobe width, ``main_lobe_bins/(N·τ_row)`` Hz;
- the nulls are ``f = k/τ_exp`` (a whole number of periods per exposure: no contrast, Fig. 3.6b);
- the channels are ``f_min + k·spacing`` up to ``f_max``, without those whose gain
  ``|sinc(f·τ_exp)|`` is below ``−max_attenuation_db`` (near a null); capacity = their number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.detect.spectrum import WINDOWS
from vlcsim.errors import ParameterError, check_choice, check_int, check_positive

#: Lowest flicker-free tag frequency (Hz), thesis §3.2.1.
FLICKER_HZ = 200.0


def exposure_gain(frequency_hz, exposure_s: float) -> np.ndarray:
    """Amplitude of a tone after a row's box integration over τ_exp, relative to τ_exp → 0."""
    return np.abs(np.sinc(np.asarray(frequency_hz, dtype=np.float64) * exposure_s))


@dataclass(frozen=True)
class Limits:
    """Detectable band and capacity (Hz unless noted); ``*_by`` say which limit is binding."""

    camera: str
    exposure_s: float
    window: str
    samples: int
    row_time_s: float
    nyquist_hz: float
    f_min_hz: float
    f_min_by: str
    f_max_hz: float
    f_max_by: str
    spacing_hz: float
    capacity: int
    channels_hz: tuple
    null_frequencies_hz: tuple

    def to_dict(self) -> dict:
        """Plain-dict form (for ``--json``)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def limits(camera: CameraPreset, *, exposure_s: float | None = None, window: str = "hann",
           samples: int | None = None, flicker_hz: float = FLICKER_HZ,
           max_attenuation_db: float = 20.0) -> Limits:
    """Frequency limits, channel spacing, capacity and exposure nulls (see module doc).

    Parameters
    ----------
    camera : CameraPreset
        Gives τ_row and the frame period.
    exposure_s : float, optional
        τ_exp (s); default the preset's.
    window : str
        Window of the detector (sets the main-lobe width, Table 3.1).
    samples : int, optional
        Profile length N (rows); default the whole frame (``camera.height``).
    flicker_hz : float
        Lowest flicker-free frequency (Hz).
    max_attenuation_db : float
        Largest exposure attenuation of the fundamental that still counts as usable (dB).
    """
    timing = camera.rolling_shutter(exposure_s=exposure_s)
    exposure_s = timing.exposure_s
    check_choice("window", window, sorted(WINDOWS))
    samples = check_int("samples", camera.height if samples is None else samples, 2)
    flicker_hz = check_positive("flicker_hz", flicker_hz, "Hz")
    max_att = check_positive("max_attenuation_db", max_attenuation_db, "dB")
    tau, nyquist = timing.row_time_s, timing.nyquist_hz
    spacing = WINDOWS[window].main_lobe_bins / (samples * tau)
    lows = {"flicker": flicker_hz, "frame": 1.0 / timing.frame_period_s, "main lobe": spacing}
    f_min_by = max(lows, key=lows.get)
    highs = {"nyquist": nyquist - spacing / 2,
             "exposure": 10 ** (max_att / 20) / (np.pi * exposure_s)}
    f_max_by = min(highs, key=highs.get)
    f_min, f_max = lows[f_min_by], highs[f_max_by]
    if f_max < f_min:
        raise ParameterError("samples", samples, f"more rows: the band is empty (f_min {f_min:g} Hz "
                             f"> f_max {f_max:g} Hz)")
    grid = f_min + spacing * np.arange(int(np.floor((f_max - f_min) / spacing)) + 1)
    channels = grid[exposure_gain(grid, exposure_s) >= 10 ** (-max_att / 20)]
    nulls = np.arange(1, int(np.floor(nyquist * exposure_s)) + 1) / exposure_s
    return Limits(camera=camera.name, exposure_s=exposure_s, window=window, samples=samples,
                  row_time_s=tau, nyquist_hz=nyquist, f_min_hz=float(f_min), f_min_by=f_min_by,
                  f_max_hz=float(f_max), f_max_by=f_max_by, spacing_hz=float(spacing),
                  capacity=int(channels.size), channels_hz=tuple(channels.tolist()),
                  null_frequencies_hz=tuple(nulls.tolist()))
