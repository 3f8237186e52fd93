"""Frequency detection on a 1-D row profile (thesis §3.3–3.4, Eq. 3.1–3.6, Table 3.1).

The tag frequencies are known in advance, so detection evaluates the DTFT of the windowed profile
at each candidate digital frequency ``ν = f·τ_row`` (cycles per row) with the Goertzel recursion,
not at the nearest FFT bin (which misses the peak when ``ν·N`` is not an integer).

SNR (Eq. 3.6): the power ``|X(ν_i)|²`` at a candidate over the noise power at that frequency,
``E|Σ w[n]u[n]e^{−j2πν_i n}|² = σ²Σw²``. The noise power is estimated from the spectrum itself:
the median of the N-point FFT power ``|X_k|²`` over bins away from DC and from the candidates'
main lobes, divided by ln 2 (the median of an exponential (χ²₂) variable is ln 2 times its
mean), which is robust to the tones and harmonics that remain among those bins. The reported SNR
is ``|X(ν_i)|²/P_noise``: signal plus noise over noise, i.e. Eq. 3.6 plus one in linear terms
(< 0.2 dB difference at the 14 dB decision level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal
import scipy.signal.windows

from vlcsim.errors import ParameterError, check_choice, check_int, check_positive
from vlcsim.timing import RollingShutter


@dataclass(frozen=True)
class WindowSpec:
    """A spectral window: scipy name and its Table 3.1 characteristics (in FFT bins)."""

    scipy_name: str
    main_lobe_bins: float
    half_power_bins: float
    side_lobe_db: float


#: Thesis Table 3.1 (values after Harris 1978). The measured highest side lobe of scipy's classic
#: Blackman window is −58.1 dB (the thesis lists −61.5 dB); the others match.
WINDOWS: dict[str, WindowSpec] = {
    "rect": WindowSpec("boxcar", 2.0, 0.89, -13.0),
    "hann": WindowSpec("hann", 4.0, 1.44, -31.0),
    "hamming": WindowSpec("hamming", 4.0, 1.30, -41.0),
    "blackman": WindowSpec("blackman", 6.0, 1.64, -61.5),
}

#: The default decision level: 14 dB (25 in linear terms, thesis §3.3.1).
SNR_THRESHOLD_DB = 14.0

#: Harmonic orders a square wave's (or a foreign light's) line is checked against: 2nd–7th.
HARMONIC_ORDERS = tuple(range(2, 8))


def get_window(name: str, samples: int) -> np.ndarray:
    """The DFT-even (periodic) window ``name`` of length ``samples`` (float64).

    Periodic windows have their spectral nulls exactly at whole bins, as in Table 3.1.
    """
    check_choice("window", name, sorted(WINDOWS))
    samples = check_int("samples", samples, 1)
    return scipy.signal.windows.get_window(WINDOWS[name].scipy_name, samples, fftbins=True)


def goertzel(x, cycles_per_sample) -> np.ndarray:
    """DTFT ``X(ν) = Σ_n x[n]·e^{−j2πνn}`` at each ν in ``cycles_per_sample`` (complex128).

    The Goertzel recursion ``s[n] = x[n] + 2cos(ω)s[n−1] − s[n−2]`` runs as a second-order IIR
    filter in :func:`scipy.signal.lfilter` (C speed, O(N) per frequency), then
    ``X(ω) = e^{−jω(N−1)}·(s[N−1] − e^{−jω}s[N−2])``. ``x`` may be (…, N); the result has shape
    ``x.shape[:-1] + ν.shape``.
    """
    x = np.asarray(x, dtype=np.float64)
    nu = np.asarray(cycles_per_sample, dtype=np.float64)
    n = x.shape[-1]
    if n < 2:
        raise ParameterError("x", f"{n} samples", "at least 2 samples")
    out = np.empty(x.shape[:-1] + (nu.size,), dtype=np.complex128)
    for i, v in enumerate(nu.ravel()):
        w = 2.0 * np.pi * v
        s = scipy.signal.lfilter([1.0], [1.0, -2.0 * np.cos(w), 1.0], x, axis=-1)
        out[..., i] = np.exp(-1j * w * (n - 1)) * (s[..., -1] - np.exp(-1j * w) * s[..., -2])
    return out.reshape(x.shape[:-1] + nu.shape)


def nearest_bin(x, cycles_per_sample) -> np.ndarray:
    """The N-point FFT value at the bin nearest to each ν (the baseline the thesis improves on)."""
    x = np.asarray(x, dtype=np.float64)
    spectrum = np.fft.rfft(x, axis=-1)
    k = np.clip(np.rint(np.asarray(cycles_per_sample, dtype=np.float64) * x.shape[-1]), 0,
                spectrum.shape[-1] - 1).astype(np.int64)
    return spectrum[..., k]


#: Ways to get the spectrum value at a candidate frequency (``method=``).
SPECTRUM_METHODS = {"dtft": goertzel, "fft": nearest_bin}


def noise_power(windowed, *, window: str, exclude_cycles=()) -> float:
    """Noise power at any one frequency, ``σ²Σw²``, estimated from the spectrum (see module doc).

    ``windowed`` is the windowed, detrended profile; bins within ``main_lobe_bins`` of DC and
    within half a main lobe of any ν in ``exclude_cycles`` are left out (unless too few remain).
    """
    windowed = np.asarray(windowed, dtype=np.float64)
    n = windowed.size
    power = np.abs(np.fft.rfft(windowed)) ** 2
    k = np.arange(power.size)
    lobe = WINDOWS[window].main_lobe_bins
    usable = (k >= lobe) & (k < n / 2)  # the Nyquist bin is χ²₁, not χ²₂
    keep = usable.copy()
    for nu in np.atleast_1d(np.asarray(exclude_cycles, dtype=np.float64)):
        keep &= np.abs(k - nu * n) > lobe / 2
    if keep.sum() < 4:
        keep = usable if usable.sum() >= 4 else k > 0
    return float(np.median(power[keep]) / np.log(2.0))


@dataclass(frozen=True)
class Spectrum:
    """Spectrum values of one profile at the candidate frequencies.

    ``power`` is ``|X(ν_i)|²``; ``snr_db`` is ``10·log10(power/noise_power)``.
    """

    frequencies_hz: tuple
    cycles_per_row: tuple
    power: tuple
    noise_power: float
    snr_db: tuple
    samples: int
    window: str
    method: str


def prepare(profile, *, window: str) -> np.ndarray:
    """The profile minus its mean, times the window (float64)."""
    x = np.asarray(profile, dtype=np.float64)
    if x.ndim != 1 or x.size < 8:
        raise ParameterError("profile", f"array of shape {x.shape}", "a 1-D profile of >= 8 rows")
    return (x - x.mean()) * get_window(window, x.size)


def analyze(profile, *, row_time_s: float, candidates_hz, window: str = "hann",
            method: str = "dtft") -> Spectrum:
    """Spectrum power and SNR (Eq. 3.6) of a detrended row profile at each candidate frequency.

    Parameters
    ----------
    profile : array (N,)
        Row profile along the readout axis (detrended; see :mod:`vlcsim.detect.background`).
    row_time_s : float
        τ_row of the image the profile came from (s); ν = f·τ_row.
    candidates_hz : sequence of float
        Candidate tag frequencies (Hz), each below the row Nyquist 1/(2τ_row).
    window, method : str
        One of :data:`WINDOWS`; one of :data:`SPECTRUM_METHODS`.
    """
    check_choice("method", method, sorted(SPECTRUM_METHODS))
    xw = prepare(profile, window=window)
    nu = digital_frequencies(candidates_hz, profile_timing(row_time_s, xw.size))
    power = np.abs(SPECTRUM_METHODS[method](xw, nu)) ** 2
    noise = noise_power(xw, window=window, exclude_cycles=nu)
    snr = 10 * np.log10(np.maximum(power, 1e-300) / max(noise, 1e-300))
    return Spectrum(frequencies_hz=tuple(float(f) for f in nu / row_time_s),
                    cycles_per_row=tuple(nu.tolist()), power=tuple(power.tolist()),
                    noise_power=noise, snr_db=tuple(snr.tolist()), samples=xw.size,
                    window=window, method=method)


def refine_peak(windowed, *, cycles_per_row: float, half_width_cycles: float) -> float:
    """The ν maximising ``|X(ν)|`` within ``cycles_per_row ± half_width_cycles`` (bounded Brent).

    ``windowed`` is the output of :func:`prepare`. The result lies between FFT bins.
    """
    lo = max(cycles_per_row - half_width_cycles, 1e-9)
    hi = min(cycles_per_row + half_width_cycles, 0.5)
    res = scipy.optimize.minimize_scalar(lambda v: -np.abs(goertzel(windowed, v)) ** 2,
                                         bounds=(lo, hi), method="bounded",
                                         options={"xatol": 1e-6 / max(windowed.size, 1)})
    return float(res.x)


def spectral_peaks(windowed, *, band_cycles: tuple, oversample: int = 8
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima of ``|X(ν)|²`` within ``band_cycles`` on a zero-padded FFT grid.

    Returns ``(ν, power)`` (cycles/row, ``|X|²``), strongest first. The grid is ``oversample``×
    finer than the FFT bins, so a peak is placed within ``1/(2·oversample·N)`` cycles/row and its
    power within the window's scalloping at that offset (< 0.1 dB for Hann at 8×). A spectrum that
    only falls away from DC inside the band has no peak there.
    """
    n = windowed.size
    lo, hi = band_cycles
    grid = np.fft.rfftfreq(oversample * n)
    power = np.abs(np.fft.rfft(windowed, oversample * n)) ** 2
    inside = np.flatnonzero((grid >= lo) & (grid <= hi))
    if inside.size == 0:
        raise ParameterError("band_cycles", band_cycles, f"a band within (0, 0.5) wider than "
                             f"{1 / (oversample * n):.3g} cycles/row")
    inside = inside[(inside > 0) & (inside < power.size - 1)]
    peaks = inside[(power[inside] > power[inside - 1]) & (power[inside] >= power[inside + 1])]
    peaks = peaks[np.argsort(-power[peaks], kind="stable")]
    return grid[peaks], power[peaks]


def find_peak(windowed, *, band_cycles: tuple, window: str, oversample: int = 8) -> float | None:
    """The strongest spectral peak (cycles/row) of ``windowed`` within ``band_cycles``.

    The highest local maximum of :func:`spectral_peaks` (``None`` when there is none), placed
    between the grid points by :func:`refine_peak`.
    """
    nu, _ = spectral_peaks(windowed, band_cycles=band_cycles, oversample=oversample)
    if nu.size == 0:
        return None
    return refine_peak(windowed, cycles_per_row=float(nu[0]),
                       half_width_cycles=1.0 / (oversample * windowed.size))


def fold(cycles_per_row) -> np.ndarray:
    """A digital frequency folded into ``[0, 0.5]`` cycles/row: where row sampling puts a tone
    of ν (or −ν, its mirror) — ``|ν − round(ν)|``."""
    nu = np.asarray(cycles_per_row, dtype=np.float64)
    return np.abs(nu - np.rint(nu))


def digital_frequencies(candidates_hz, timing: RollingShutter, *,
                        name: str = "candidates_hz") -> np.ndarray:
    """ν = f·τ_row (cycles per row) of each candidate, after checking it against the row Nyquist
    (:meth:`RollingShutter.check_frequency`, the one check every detector path uses)."""
    f = np.atleast_1d(np.asarray(candidates_hz, dtype=np.float64))
    if f.ndim != 1 or f.size == 0:
        raise ParameterError(name, candidates_hz, "a non-empty list of frequencies in Hz")
    for v in f.tolist():
        timing.check_frequency(v, name)
    return timing.digital_frequency(f)


def profile_timing(row_time_s: float, samples: int) -> RollingShutter:
    """The timing of a ``samples``-row profile read every ``row_time_s`` (exposure one row)."""
    row_time_s = check_positive("row_time_s", row_time_s, "s")
    return RollingShutter(rows=samples, columns=1, row_time_s=row_time_s, exposure_s=row_time_s)
