"""Tone tests with a known false-alarm rate (CFAR) on short row profiles (issue 20).

The thesis rule (:mod:`.spectrum`: Hann-windowed DTFT, a noise floor from the spectrum's median,
14 dB) needs about three band periods over a blob before the window's main lobe clears DC, and its
14 dB has no stated false-alarm probability. Here the tone is tested by least squares over the
blob's own rows, with everything else that shapes the profile as nuisance regressors:

``y[n] = Σ_j b_j·P_j(x_n) + Σ_{h≥2} (α_h cos 2πhνn + β_h sin 2πhνn)``
``       + α₁ cos 2πνn + β₁ sin 2πνn + e[n]``

with Legendre polynomials ``P_j`` (the detrend) and the 2nd, 3rd… harmonics of the candidate
below 0.45 cycles/row (a square wave's). (The blob's outline is not a regressor: its filled
mask's width per row follows the bands, and would absorb the tone.) The test of
``α₁ = β₁ = 0`` is the classical F test of nested linear models,

``F = ((RSS₀ − RSS₁)/2) / (RSS₁/(N − p₁))  ~  F(2, N − p₁)``  under white Gaussian noise,

exact for any N, whatever the nuisance fit absorbs: its p-value is the probability that noise
alone gives a statistic this large at this candidate. With C candidates tested on one region the
per-candidate level is ``α/C`` (Bonferroni), so the expected number of false ids per noise-only
region is at most ``α`` (:func:`candidate_level`).

The frequency is then fitted between bins (:func:`fit_frequency`: the ν that minimises RSS₁ near
the candidate) with its Cramér–Rao σ (:func:`frequency_crb`), and a tag must be *consistent*:

- its fitted frequency lies within the tolerance (the tags' clock error) plus 3σ of the candidate
  and nearer to it than to any other candidate — an LED that is not among the candidates is not
  given a neighbour's id;
- its harmonics are no larger than its fundamental (for any pulse train of duty D,
  ``|sin(hπD)| ≤ h·|sin(πD)|``, so the h-th harmonic's amplitude ``|sin(hπD)|/h`` never exceeds
  the fundamental's, and the exposure's sinc only lowers it) — a candidate at a sub-harmonic of
  a stronger line is not that line;
- its bands are straight across the blob (:func:`column_coherence`): a rolling shutter's bands
  lie along the sensor rows, so every column strip of the blob sees the same band phase, while
  a textured bright surface (a doorway, a poster) has a phase that varies from strip to strip.

Written by hand (numpy least squares and scipy's F and χ² distributions): no maintained library
offers a nuisance-regressor tone test on a profile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats

from vlcsim.detect.spectrum import fold
from vlcsim.errors import ParameterError, check_range

#: Highest harmonic order modelled as a nuisance (a square wave's 2nd and 3rd).
NUISANCE_HARMONICS = 3

#: Harmonics at or above this digital frequency (cycles/row) are left out of the model (they
#: fold near the row Nyquist, where a cos/sin pair is nearly degenerate).
HARMONIC_CEILING = 0.45

#: Default expected number of false ids per noise-only region (all candidates together).
FALSE_ALARM = 1e-3

#: Level of the check that a line stands above its residual's spectral floor (per candidate):
#: a check of structure, not the stated false-alarm rate (that is the strips' test's).
FLOOR_LEVEL = 1e-2

#: Default level of the coherence test: a tag whose bands are straight is vetoed this rarely.
COHERENCE_LEVEL = 1e-3

#: The in-phase share of the strips' tone power below which an incoherent region is vetoed.
MIN_COHERENCE = 0.8


@dataclass(frozen=True)
class ToneFit:
    """Least-squares fit of one candidate tone (see module doc).

    ``statistic`` is F, ``p_value`` its single-candidate false-alarm probability,
    ``amplitude`` the fundamental's amplitude (profile units) and ``phase_rad`` its phase (of
    ``cos(2πνn + φ)``), ``coefficients`` (α₁, β₁), ``covariance`` their 2×2 covariance,
    ``harmonic_amplitudes`` the 2nd, 3rd… amplitudes fitted, ``residual_variance`` RSS₁/(N − p₁),
    ``noise_variance`` the noise variance per row the test used (the residual's, or the
    column strips' estimate: :func:`strip_noise`) with ``dof`` degrees of freedom, ``samples``
    = N. ``floor_p_value`` is the same test against the residual's spectral floor
    (:func:`spectral_floor`): a light whose rows carry broadband structure (a mains or dimmer
    waveform, a texture's edges) has a high floor, a tag's residual only a few lines.
    """

    cycles_per_row: float
    statistic: float
    p_value: float
    amplitude: float
    phase_rad: float
    coefficients: tuple
    covariance: np.ndarray
    harmonic_amplitudes: tuple
    residual_variance: float
    noise_variance: float
    dof: int
    samples: int
    floor_p_value: float = 1.0

    @property
    def amplitude_sigma(self) -> float:
        """Standard deviation of the fundamental's amplitude estimate (profile units)."""
        return float(np.sqrt(max(np.trace(self.covariance) / 2, 0.0)))


def nuisance(samples: int, *, degree: int, outline=None) -> np.ndarray:
    """(N, degree + 1) Legendre polynomials of degree 0…``degree`` over the rows, and the
    blob's ``outline`` (its width per row) as one more column when it is not constant."""
    x = np.linspace(-1.0, 1.0, samples)
    base = np.polynomial.legendre.legvander(x, degree)
    if outline is None:
        return base
    c = np.asarray(outline, dtype=np.float64)
    if c.shape != (samples,):
        raise ParameterError("outline", f"shape {c.shape}", f"one width per row ({samples})")
    if np.ptp(c) <= 1e-9 * max(np.abs(c).max(), 1e-300):
        return base
    return np.hstack([base, (c / np.abs(c).max())[:, None]])


def _tones(samples: int, nu: float, orders) -> np.ndarray:
    n = np.arange(samples, dtype=np.float64)
    cols = []
    for h in orders:
        w = 2.0 * np.pi * h * nu * n
        cols += [np.cos(w), np.sin(w)]
    return np.stack(cols, axis=1) if cols else np.empty((samples, 0))


def harmonic_orders(nu: float, harmonics: int = NUISANCE_HARMONICS) -> list[int]:
    """The nuisance harmonic orders 2…``harmonics`` of ``nu`` below :data:`HARMONIC_CEILING`."""
    return [h for h in range(2, harmonics + 1) if h * nu < HARMONIC_CEILING]


def _rss(y, design):
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    r = y - design @ coef
    return float(r @ r), coef


def envelope(y, base) -> np.ndarray:
    """The light's shape along the rows: ``y``'s least-squares fit by the nuisance ``base``,
    scaled to a peak of 1 — or ones where that fit is not positive on every row (a profile
    with its light removed, e.g. by a high-pass or a subtraction, has no envelope)."""
    coef, *_ = np.linalg.lstsq(base, y, rcond=None)
    fit = base @ coef
    return fit / fit.max() if fit.min() > 0 else np.ones_like(fit)


def designs(y, nu: float, base, harmonics: int = NUISANCE_HARMONICS):
    """The null and full designs of the tone test at ``nu`` on profile ``y``: ``base`` plus
    the harmonics, and those plus the fundamental's cos/sin (its last two columns). The tones
    are multiplied by the light's :func:`envelope`: a tag modulates its light, so its bands
    are as deep as the light is bright, and fade with a dome's glow."""
    e = envelope(y, base)[:, None]
    x0 = np.hstack([base, e * _tones(y.size, nu, harmonic_orders(nu, harmonics))])
    return x0, np.hstack([x0, e * _tones(y.size, nu, [1])])


def tone_test(profile, *, cycles_per_row: float, degree: int = 3,
              harmonics: int = NUISANCE_HARMONICS, base=None, noise=None) -> ToneFit:
    """The F test of a tone at ``cycles_per_row`` in ``profile`` (see module doc).

    ``base`` (N, q) replaces the polynomial design of ``degree`` (callers that test many
    candidates on one profile build it once with :func:`nuisance`). ``noise = (variance, dof)``
    replaces the residual's noise estimate (:func:`strip_noise`): ``F ~ F(2, dof)``.
    """
    y = np.asarray(profile, dtype=np.float64)
    nu = float(cycles_per_row)
    if y.ndim != 1:
        raise ParameterError("profile", f"array of shape {y.shape}", "a 1-D row profile")
    check_range("cycles_per_row", nu, 0.0, 0.5, low_open=True, high_open=True)
    x0, x1 = designs(y, nu, nuisance(y.size, degree=degree) if base is None else base, harmonics)
    dof = y.size - x1.shape[1]
    if dof < 2:
        raise ParameterError("profile", f"{y.size} rows",
                             f"more rows than the {x1.shape[1]} parameters of the tone model")
    rss0, _ = _rss(y, x0)
    rss1, coef = _rss(y, x1)
    residual = rss1 / dof
    sigma2, dof = (residual, dof) if noise is None else (float(noise[0]), int(noise[1]))
    stat = (rss0 - rss1) / 2 / max(sigma2, 1e-300)
    p = float(scipy.stats.f.sf(max(stat, 0.0), 2, dof))
    floor, floor_dof = spectral_floor(y - x1 @ coef, [nu * h for h in range(1, harmonics + 1)],
                                      skip_bins=base.shape[1] if base is not None else degree + 1)
    floor_p = float(scipy.stats.f.sf(max((rss0 - rss1) / 2 / max(floor, 1e-300), 0.0), 2,
                                     floor_dof))
    a, b = float(coef[-2]), float(coef[-1])
    try:
        cov = sigma2 * np.linalg.inv(x1.T @ x1)[-2:, -2:]
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), np.inf)
    k = x0.shape[1] - 2 * len(harmonic_orders(nu, harmonics))
    harm = coef[k:-2].reshape(-1, 2)
    return ToneFit(cycles_per_row=nu, statistic=float(stat), p_value=p,
                   amplitude=float(np.hypot(a, b)), phase_rad=float(np.arctan2(-b, a)),
                   coefficients=(a, b), covariance=cov,
                   harmonic_amplitudes=tuple(float(v) for v in np.hypot(harm[:, 0], harm[:, 1])),
                   residual_variance=float(residual), noise_variance=float(sigma2), dof=int(dof),
                   samples=int(y.size), floor_p_value=floor_p)


def spectral_floor(residual, lines_cycles, *, skip_bins: int) -> tuple[float, int]:
    """Noise variance per row from the median of a residual's periodogram, and its equivalent
    degrees of freedom (for the F distribution of a test against it).

    For white noise of variance σ² the ordinates ``|R_k|²`` are σ²N·χ²₂/2 and their median is
    σ²N·ln 2, so ``median/(N ln 2)`` estimates σ²; a few unmodelled lines do not move it (as in
    Eq. 3.6's floor, :func:`.spectrum.noise_power`). The bins the fit suppressed are left out:
    the first ``skip_bins`` (the polynomial and outline) and those within one bin of the fitted
    lines. The median of M exponentials has a relative variance ≈ 1/(M·ln²2), that of a χ²_d/d
    2/d, hence d ≈ 2M·ln²2."""
    r = np.asarray(residual, dtype=np.float64)
    n = r.size
    power = np.abs(np.fft.rfft(r)) ** 2
    k = np.arange(power.size)
    keep = (k >= max(skip_bins, 1)) & (k < n / 2)
    for nu in np.atleast_1d(lines_cycles):
        keep &= np.abs(k - fold(nu) * n) > 1.0
    if keep.sum() < 4:
        keep = (k >= 1) & (k < n / 2)
    m = int(keep.sum())
    return float(np.median(power[keep]) / (n * np.log(2.0))), max(2, int(2 * m * np.log(2.0) ** 2))


def strip_noise(strip_profiles, weights, bases, *, cycles_per_row: float,
                harmonics: int = NUISANCE_HARMONICS) -> tuple[float, int] | None:
    """The noise variance per row of the region's profile ``Σ_k ω_k·y_k``, from what its column
    strips ``y_k`` do not share, and its degrees of freedom; ``None`` with < 2 strips.

    A tag's bands, their aliased harmonics and the light's shape along the rows are the same in
    every strip up to a gain; noise (and a texture) is not. Each strip is fitted with its own
    nuisance design ``bases[k]`` (its polynomial and outline) plus the tone and harmonics at
    ``cycles_per_row``; the residuals' common part (their weighted mean, scaled per strip) is
    removed, and what remains estimates the pixel noise: with strip ``k`` the mean of ``w_k``
    columns (``weights`` ∝ ``w_k``, var(``y_k``) = σ²/w_k), var(profile) = σ²·Σω_k²/w_k with
    ``ω_k = w_k/Σw``. Exact in expectation for white noise; deterministic structure that the
    strips share (an unmodelled alias of a harmonic beating with the fundamental) stays out of
    it, unlike the profile's own residual.
    """
    y = np.asarray(strip_profiles, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if y.ndim != 2 or y.shape[0] < 2:
        return None
    k, n = y.shape
    residuals, ranks = [], []
    for yk, base in zip(y, bases, strict=True):
        _, x1 = designs(yk, float(cycles_per_row), base, harmonics)
        coef, rank = np.linalg.lstsq(x1, yk, rcond=None)[::2]
        residuals.append(yk - x1 @ coef)
        ranks.append(int(rank))
    r = np.asarray(residuals)
    common = (w[:, None] * r).sum(axis=0) / w.sum()
    gains = r @ common / max(float(common @ common), 1e-300)
    e = r - gains[:, None] * common
    # Degrees of freedom: the strips' residuals, less the common residual (it spans the
    # residual space of one strip) and one gain per strip but the first.
    dof = sum(n - p for p in ranks) - (n - min(ranks)) - (k - 1)
    if dof < 2:
        return None
    sigma2_pixel = float(np.sum(w[:, None] * e * e)) / dof
    omega = w / w.sum()
    return sigma2_pixel * float(np.sum(omega ** 2 / w)), dof


def candidate_level(false_alarm: float, candidates: int) -> float:
    """Per-candidate p-value level for an expected ``false_alarm`` false ids per noise-only
    region over ``candidates`` candidates (Bonferroni: the expectation is exactly the sum)."""
    check_range("false_alarm", false_alarm, 0.0, 1.0, low_open=True, high_open=True)
    return float(false_alarm) / max(int(candidates), 1)


def threshold_statistic(level: float, dof: int) -> float:
    """The F value a single candidate must exceed at p-value ``level`` (``dof`` = N − p₁)."""
    return float(scipy.stats.f.isf(level, 2, dof))


def frequency_crb(fit: ToneFit) -> float:
    """Cramér–Rao σ of the fitted frequency (cycles/row) of a real sinusoid of the fit's
    amplitude A in white noise σ² over N rows (Kay 1993, Eq. 3.41):
    ``var(ν̂) ≥ 12 / ((2π)²·η·N·(N² − 1))``, ``η = A²/(2σ²)``. σ² is the fit's residual
    variance, which holds what the model misses besides the noise (so the σ is not below what
    the profile supports)."""
    n = fit.samples
    eta = fit.amplitude ** 2 / (2 * max(fit.residual_variance, 1e-300))
    return float(np.sqrt(12.0 / ((2 * np.pi) ** 2 * max(eta, 1e-300) * n * (n * n - 1))))


def fit_frequency(profile, *, cycles_per_row: float, span_cycles: float, base,
                  harmonics: int = NUISANCE_HARMONICS, noise=None) -> ToneFit:
    """The tone fit at the ν within ``cycles_per_row ± span_cycles`` that minimises the residual
    (a grid of ⅛ bin, then bounded Brent around its best point); ``noise`` as in
    :func:`tone_test` for the returned fit."""
    y = np.asarray(profile, dtype=np.float64)
    n = y.size
    lo = max(cycles_per_row - span_cycles, 0.5 / n)
    hi = min(cycles_per_row + span_cycles, 0.5 - 0.5 / n)
    if not hi > lo:
        return tone_test(y, cycles_per_row=cycles_per_row, base=base, harmonics=harmonics,
                         noise=noise)

    def rss(v):
        fit = tone_test(y, cycles_per_row=float(v), base=base, harmonics=harmonics)
        return fit.residual_variance

    grid = np.linspace(lo, hi, max(3, int(np.ceil((hi - lo) * n * 8)) + 1))
    values = [rss(v) for v in grid]
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if b > a:
        best = scipy.optimize.minimize_scalar(rss, bounds=(a, b), method="bounded",
                                              options={"xatol": 1e-4 / n}).x
    else:
        best = grid[i]
    return tone_test(y, cycles_per_row=float(best), base=base, harmonics=harmonics, noise=noise)


@dataclass(frozen=True)
class Coherence:
    """Band-phase coherence across ``strips`` column strips: ``in_phase_share`` is the share of
    the strips' (noise-normalised) tone power in phase with the whole blob's (1: straight bands;
    about ½ for phases at random), ``p_value`` the probability of a quadrature scatter this large
    if the bands were straight (χ² with strips − 1 degrees of freedom)."""

    strips: int
    in_phase_share: float
    p_value: float


def column_coherence(strip_profiles, *, cycles_per_row: float, phase_rad: float, bases,
                     harmonics: int = NUISANCE_HARMONICS) -> Coherence | None:
    """The coherence of the band phase over ``strip_profiles`` (K, N) (see module doc).

    Each strip's tone ``a_k`` is fitted with its nuisance design ``bases[k]``; its component
    in quadrature with the whole blob's phase, ``q_k``, is noise if the bands are straight, with
    the variance its fit gives, so ``Q = Σ q_k²/var(q_k) ~ χ²(K − 1)``. ``None`` with < 3 strips.
    """
    strips = np.asarray(strip_profiles, dtype=np.float64)
    if strips.ndim != 2 or strips.shape[0] < 3:
        return None
    # (cos, sin) coefficients of cos(2πνn + φ) are (cos φ, −sin φ): in phase along u, quadrature v.
    u = np.array([np.cos(phase_rad), -np.sin(phase_rad)])
    v = np.array([np.sin(phase_rad), np.cos(phase_rad)])
    q_norm, r_norm = [], []
    for y, base in zip(strips, bases, strict=True):
        if np.ptp(y) <= 0:
            continue
        fit = tone_test(y, cycles_per_row=cycles_per_row, base=base, harmonics=harmonics)
        c = np.asarray(fit.coefficients)
        vq, vr = float(v @ fit.covariance @ v), float(u @ fit.covariance @ u)
        if not (np.isfinite(vq) and vq > 0 and vr > 0):
            continue
        q_norm.append((v @ c) ** 2 / vq)
        r_norm.append((u @ c) ** 2 / vr)
    k = len(q_norm)
    if k < 3:
        return None
    q, r = float(np.sum(q_norm)), float(np.sum(r_norm))
    return Coherence(strips=k, in_phase_share=r / max(q + r, 1e-300),
                     p_value=float(scipy.stats.chi2.sf(q, k - 1)))
