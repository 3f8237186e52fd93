"""Rows of a reduced-size preset: each averages its native sub-rows' staggered exposure windows.

A preset scaled to fewer rows (:meth:`vlcsim.camera.CameraPreset.scaled`) keeps its frame period,
so a binned row spans ``b = native_rows/rows`` native rows read out ``τ_sub = τ_row/b`` apart.
Binning the native sensor averages those sub-rows, each exposed over its own window: binned row
``r`` covers the native rows ``u ∈ [b·r, b·(r + 1))`` and its LED weight is

    M_bin(r) = (1/b) ∫_{b·r}^{b·(r+1)} M(⌊u⌋) du,   M(n) = mean over [t + n·τ_sub, … + τ_exp],

i.e. the mean of the ``b`` sub-row means (a non-integer ``b`` weights the two partly covered rows
by their overlap). This is :data:`ROW_BINNING` ``"sub-rows"``, the default. It equals the native
render binned wherever an LED's image is uniform across the sub-rows of a binned pixel (a blob's
interior, a lit wall); on a blob's top or bottom edge the weight of the partly covered pixel is the
mean over all its sub-rows instead of the lit ones only.

``"video"`` is the binned video mode of sensors that bin rows in the analogue domain (charge or
source-follower binning of same-colour rows, as in 2×2 video modes): the sub-rows are reset and
read together, so the binned row has one window ``[t + r·τ_row, … + τ_exp]``.

The bin factor is not stored on a preset: it is ``fy_native/fy`` against the registry preset of the
same name (:func:`vlcsim.camera.get_preset`), 1 for a native, cropped or unregistered camera.
"""

from __future__ import annotations

import numpy as np

from vlcsim.camera import PRESETS, CameraPreset
from vlcsim.timing import RollingShutter
from vlcsim.waveforms import Waveform

#: How a row of a reduced-size preset integrates: name → meaning (see the module docstring).
ROW_BINNING = {"sub-rows": "mean over the native sub-rows' staggered windows (physical binning)",
               "video": "one window per binned row (analogue-binned video mode)"}
DEFAULT_ROW_BINNING = "sub-rows"
_UNIT_TOLERANCE = 1e-9


def sub_rows(camera: CameraPreset) -> float:
    """Native sensor rows per row of ``camera`` (``fy_native/fy``; 1 when not a reduced preset)."""
    native = PRESETS.get(camera.name)
    if native is None:
        return 1.0
    b = native.fy_px / camera.fy_px
    return b if b > 1 + _UNIT_TOLERANCE else 1.0


def binned_means(waveform: Waveform, timing: RollingShutter, bins: float,
                 frame: int = 0) -> np.ndarray:
    """``M_bin(r)`` (float64, (rows,)): the waveform's mean over the ``bins`` sub-rows of each row.

    Sub-row ``n`` exposes over ``[t_frame + n·τ_row/bins, … + τ_exp]``; ``bins = 1`` gives the
    plain window means. The integral over the continuous sub-row coordinate is the difference of
    the cumulative sub-row sum at ``bins·r`` and ``bins·(r + 1)`` (float64, exact for integer
    ``bins``).
    """
    if bins <= 1 + _UNIT_TOLERANCE:
        windows = timing.row_windows(frame=frame)
        return waveform.mean(windows[:, 0], windows[:, 1])
    t_frame = timing.t0_s + frame * timing.frame_period_s
    n = np.arange(int(np.ceil(timing.rows * bins)) + 1)
    start = t_frame + n * (timing.row_time_s / bins)
    sub = waveform.mean(start, start + timing.exposure_s)
    cumulative = np.concatenate([[0.0], np.cumsum(sub)])
    edges = bins * np.arange(timing.rows + 1)
    whole = np.minimum(np.floor(edges).astype(np.int64), n.size - 1)
    at_edges = cumulative[whole] + (edges - whole) * sub[whole]
    return np.diff(at_edges) / bins
