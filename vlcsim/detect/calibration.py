"""τ_row calibration from a frequency sweep (thesis §3.1, Fig. 3.2).

A tag at f Hz appears in the row profile at ``ν = f·τ_row`` cycles per row. With images of tags
swept over 200–2000 Hz, the DTFT peak of each profile (found between FFT bins, not at a bin) is
fitted with a line ``ν = τ_row·f + b`` by least squares; the slope is τ_row and its standard
error comes from the residuals (:func:`scipy.stats.linregress`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

from vlcsim.detect.background import detrend
from vlcsim.detect.spectrum import WINDOWS, find_peak, prepare
from vlcsim.errors import ParameterError, check_int, check_positive

#: A fitted τ_row must exceed this many standard errors, and lie below MAX_ROW_TIME_S (s).
SIGNIFICANCE = 3.0
MAX_ROW_TIME_S = 1.0


@dataclass(frozen=True)
class RowTimeFit:
    """Line fit of peak digital frequency (cycles/row) against tag frequency (Hz)."""

    row_time_s: float
    stderr_s: float
    intercept_cycles: float
    r_value: float
    frequencies_hz: tuple
    peak_cycles_per_row: tuple

    @property
    def row_rate_hz(self) -> float:
        """1/τ_row (Hz), the row sampling rate."""
        return 1.0 / self.row_time_s


def peak_digital_frequency(profile_values, *, window: str = "hann", band_cycles=None,
                           detrend_degree: int = 3) -> float:
    """Cycles per row of the strongest DTFT peak of a row profile (refined between bins).

    ``band_cycles`` (lo, hi) limits the search; default from one main lobe above DC to 0.5.
    """
    prof = detrend(profile_values, degree=detrend_degree)
    xw = prepare(prof, window=window)
    if band_cycles is None:
        band_cycles = (WINDOWS[window].main_lobe_bins / xw.size, 0.5)
    nu = find_peak(xw, band_cycles=tuple(band_cycles), window=window)
    if nu is None:
        raise ParameterError("profile", "a spectrum with no peak in the band",
                             f"a tone between {band_cycles[0]:.4g} and {band_cycles[1]:.4g} "
                             "cycles/row")
    return nu


def fit_row_time(frequencies_hz, peak_cycles_per_row) -> RowTimeFit:
    """Least-squares line through (f, ν): slope τ_row (s) with its standard error."""
    f = np.asarray(frequencies_hz, dtype=np.float64)
    nu = np.asarray(peak_cycles_per_row, dtype=np.float64)
    if f.ndim != 1 or f.shape != nu.shape or f.size < 3 or np.ptp(f) <= 0:
        raise ParameterError("frequencies_hz", f.tolist(),
                             "at least 3 distinct frequencies, one peak each")
    fit = scipy.stats.linregress(f, nu)
    slope, stderr = float(fit.slope), float(fit.stderr)
    # ν = f·τ_row rises with f: a slope that is not clearly positive (frequencies given out of
    # order, one photo for every frequency) is no readout time, however well the line fits.
    if not (np.isfinite(slope) and slope > 0 and not slope <= SIGNIFICANCE * stderr):
        margin = f" by more than {SIGNIFICANCE:g} standard errors ({SIGNIFICANCE * stderr:.3g} s)" \
            if np.isfinite(stderr) and stderr > 0 else ""
        raise ParameterError("row_time_s", slope, f"a readout time above 0{margin}: the peaks "
                             "must rise with the tag frequency (check the order of the "
                             "frequencies and that each photo shows its own tag)")
    if slope > MAX_ROW_TIME_S:
        raise ParameterError("row_time_s", slope, f"a readout time <= {MAX_ROW_TIME_S:g} s per row")
    return RowTimeFit(row_time_s=float(fit.slope), stderr_s=float(fit.stderr),
                      intercept_cycles=float(fit.intercept), r_value=float(fit.rvalue),
                      frequencies_hz=tuple(f.tolist()), peak_cycles_per_row=tuple(nu.tolist()))


def calibrate_row_time(profiles, frequencies_hz, *, window: str = "hann",
                       row_time_guess_s: float | None = None, detrend_degree: int = 3
                       ) -> RowTimeFit:
    """τ_row from row profiles of tags at ``frequencies_hz`` (one profile per frequency).

    With ``row_time_guess_s``, each peak is searched within ±30% of ``f·guess`` (which keeps a
    strong harmonic from being taken for the fundamental). Without it the peaks are first searched
    over the whole band, then once more within ±30% of the first line fit's prediction (so a few
    profiles whose harmonic won do not bias the slope).
    """
    freqs = np.asarray(frequencies_hz, dtype=np.float64)
    profiles = list(profiles)
    if len(profiles) != freqs.size:
        raise ParameterError("profiles", f"{len(profiles)} profiles",
                             f"one per frequency ({freqs.size})")
    check_int("detrend_degree", detrend_degree, 0)

    def peaks(predicted):
        out = []
        for prof, nu0 in zip(profiles, predicted, strict=True):
            band = None if nu0 is None else (0.7 * nu0, min(1.3 * nu0, 0.5))
            out.append(peak_digital_frequency(prof, window=window, band_cycles=band,
                                              detrend_degree=detrend_degree))
        return out

    if row_time_guess_s is not None:
        guess = check_positive("row_time_guess_s", row_time_guess_s, "s")
        return fit_row_time(freqs, peaks(freqs * guess))
    first = fit_row_time(freqs, peaks([None] * freqs.size))
    return fit_row_time(freqs, peaks(first.intercept_cycles + first.row_time_s * freqs))
