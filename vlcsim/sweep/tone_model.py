"""The sampled model of a tag's row sequence: a sum over the harmonics that alias after row sampling.

A rolling-shutter row ``r`` integrates the LED over ``[t_r, t_r + τ_exp]``, ``t_r = t0 + r·τ_row``.
For a periodic waveform ``m(t) = g(f·t + φ/2π)`` with Fourier coefficients ``C_n`` of ``g`` (one
period, ``u ∈ [0, 1)``), the window mean is the waveform convolved with the exposure box, sampled
at the rows::

    M(r) = C_0 + Σ_{n≥1} 2·Re[C_n · sinc(n·f·τ_exp) · e^{i2πn(f·(t_r + τ_exp/2) + φ/2π)}]

Harmonic ``n`` appears in the row sequence at the digital frequency ``n·f·τ_row`` (cycles/row),
i.e. at ``n·ν mod 1`` with ``ν = f·τ_row``: when ``τ_exp ≲ τ_row`` the ``sinc`` no longer
suppresses the odd harmonics, and those with ``(n ∓ 1)·ν`` (nearly) an integer fold onto the
fundamental (``n ± 1`` multiples of 1/ν), those with ``n·ν`` (nearly) an integer onto the mean
level. The continuous-time fundamental ``(2/π)·sin(πD)·|sinc(f·τ_exp)|`` alone misses both
(0.8–1.09 of the rendered tone depth in ``vlcsim/data/example_sweep.toml``).

Truncation: a square wave's ``g`` has total variation 2 per period, so ``|C_n| ≤ 1/(πn)``, and
``|sinc(x)| ≤ 1/(π|x|)``; the harmonics above ``N`` change any ``M(r)`` by at most
``2/(π²·f·τ_exp·N)`` (:func:`truncation_bound`).

``f`` is the frequency the LED runs at, ``frequency_hz·(1 + frequency_error)``
(:func:`actual_frequency_hz`), not the channel the detector is given: an oscillator offset moves
the tone off the candidate, and the metric evaluated at the candidate sees that. A waveform
without a series (:attr:`vlcsim.waveforms.Waveform.has_series`: a square wave with edge jitter,
one seeded table of edge displacements, or first-order edges) gives its own exact window means
(:meth:`vlcsim.waveforms.Waveform.mean`, the same realisation of the jitter as the render's), so
the model is exact for every tag waveform. The coefficients are the waveform's own
(:meth:`vlcsim.waveforms.Waveform.fourier_coefficients`): a new tag needs nothing here.
"""

from __future__ import annotations

import math

import numpy as np

#: Row-sequence error (absolute, in units of the LED's full level) the harmonic count aims for.
TOLERANCE = 1e-6
#: Most harmonics summed; :func:`truncation_bound` gives the error actually reached.
MAX_HARMONICS = 2**16
_CHUNK = 4096


def actual_frequency_hz(waveform) -> float:
    """The frequency the LED runs at (Hz, :attr:`~vlcsim.waveforms.Waveform.actual_frequency_hz`):
    ``frequency_hz·(1 + frequency_error)`` for a square wave; ``frequency_hz`` stays the
    detector's candidate."""
    return float(waveform.actual_frequency_hz)


def has_series(waveform) -> bool:
    """Whether :func:`harmonic_coefficients` describes the waveform (a sine, a square wave
    without edge jitter and first-order edges)."""
    return bool(waveform.has_series)


def harmonic_coefficients(waveform, n: np.ndarray) -> np.ndarray:
    """Fourier coefficients ``C_n`` (complex, n ≥ 1) of one period ``g(u)`` of the waveform
    (:meth:`~vlcsim.waveforms.Waveform.fourier_coefficients`): square wave, the trapezoid of its
    edges; sine, ``C_1 = depth/(4i)`` alone. A TypeError without a series (:func:`has_series`)."""
    return waveform.fourier_coefficients(np.asarray(n, dtype=np.float64))


def mean_level(waveform) -> float:
    """``C_0``, the long-term mean of the waveform."""
    return float(waveform.average)


def truncation_bound(frequency_hz: float, exposure_s: float, harmonics: int) -> float:
    """Largest change of any ``M(r)`` from the harmonics above ``harmonics``: ``2/(π² f τ N)``."""
    return 2.0 / (np.pi**2 * frequency_hz * exposure_s * harmonics)


def harmonic_count(frequency_hz: float, exposure_s: float, tolerance: float = TOLERANCE) -> int:
    """Harmonics needed for :func:`truncation_bound` ≤ ``tolerance`` (at most MAX_HARMONICS)."""
    needed = math.ceil(2.0 / (np.pi**2 * frequency_hz * exposure_s * tolerance))
    return int(min(max(needed, 1), MAX_HARMONICS))


def sampled_row_means(waveform, row_start_s, exposure_s: float, *,
                      harmonics: int | None = None) -> np.ndarray:
    """``M(r)``: the waveform's mean over ``[t_r, t_r + τ_exp]`` from its harmonic series.

    ``row_start_s`` are the rows' exposure starts (s); ``harmonics`` defaults to
    :func:`harmonic_count`. Summed in blocks of 4096 harmonics (memory ``rows × 4096`` complex).
    A waveform without a series (:func:`has_series`: jitter, first-order edges) gives its exact
    window means :meth:`~vlcsim.waveforms.Waveform.mean` (``harmonics`` unused); one whose series
    ends (``series_harmonics``: a sine's 1) sums no further.
    """
    t = np.asarray(row_start_s, dtype=np.float64)
    if not has_series(waveform):
        return waveform.mean(t, t + exposure_s)
    f = actual_frequency_hz(waveform)
    count = harmonic_count(f, exposure_s) if harmonics is None else int(harmonics)
    if waveform.series_harmonics is not None:
        count = min(count, waveform.series_harmonics)
    cycles = f * (t + exposure_s / 2) + waveform.phase_rad / (2 * np.pi)
    frac = cycles - np.floor(cycles)  # exact phase per row, no large arguments in exp()
    out = np.full(t.shape, mean_level(waveform))
    for start in range(1, count + 1, _CHUNK):
        n = np.arange(start, min(start + _CHUNK, count + 1), dtype=np.float64)
        amplitude = harmonic_coefficients(waveform, n) * np.sinc(n * f * exposure_s)
        phases = np.exp(2j * np.pi * np.multiply.outer(frac, n))
        # An elementwise product and numpy's pairwise sum, not BLAS: the same bits on every
        # machine and thread count (stores from different executors are identical).
        out += 2 * np.real((phases * amplitude).sum(axis=-1))
    return out


class HarmonicSeries:
    """A waveform whose window means come from :func:`sampled_row_means` (the model), with the
    ``mean(start, end)`` interface of :mod:`vlcsim.waveforms`, so the sub-row binning of
    :func:`vlcsim.render.binning.binned_means` applies to the model as to the render."""

    def __init__(self, waveform, harmonics: int | None = None):
        self.waveform, self.harmonics = waveform, harmonics

    def mean(self, start_s, end_s) -> np.ndarray:
        start = np.asarray(start_s, dtype=np.float64)
        exposure = np.unique(np.asarray(end_s, dtype=np.float64) - start)
        return sampled_row_means(self.waveform, start, float(np.median(exposure)),
                                 harmonics=self.harmonics)
