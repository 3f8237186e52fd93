"""Tone tests with a stated false-alarm rate (CFAR) on short row profiles.

The thesis rule (:mod:`.spectrum`: Hann-windowed DTFT, a noise floor from the spectrum's median,
14 dB) needs about three band periods over a blob before the window's main lobe clears DC, and
its 14 dB has no stated false-alarm probability. Here each candidate is tested by least squares
over the blob's own rows, with what else shapes the profile as nuisance regressors:

``y[n] = Σ_j b_j·B_j[n] + e(n)·Σ_{h≥2} (α_h cos 2πhνn + β_h sin 2πhνn)``
``       + e(n)·(α₁ cos 2πνn + β₁ sin 2πνn) + noise``

with ``B`` the nuisance design (:func:`nuisance`: Legendre polynomials, the detrend, and the
blob's outline, its width per row) and ``e`` the light's envelope along the rows (the nuisance
fit, clipped at zero and scaled to a peak of 1; ones for a profile whose light was removed,
which swings both ways): a tag modulates its light, so its bands are as deep as the light is
bright and fade with a dome's glow. The harmonics 2, 3 below 0.45 cycles/row are nuisances (a
square wave's). The test of ``α₁ = β₁ = 0`` is the F test of nested linear models,

``F = ((RSS₀ − RSS₁)/2) / σ̂²  ~  F(2, d)``  under white Gaussian noise,

with σ̂² the noise variance per row of the profile and d its degrees of freedom: the residual's
(``RSS₁/(N − p₁)``, the classical test, exact for any N) or, on a blob, the noise the blob's
column strips do not share (:func:`strip_noise`): deterministic structure along the rows that
the model misses (a harmonic aliased next to the fundamental, a dome's shape) is common to every
strip and stays out of it, while a texture's rows differ from strip to strip and count as noise.
The p-value is the probability that noise alone gives a statistic this large at this candidate;
with C candidates on one region the per-candidate level is ``α/C`` (Bonferroni), so the expected
number of false ids per noise-only region is at most ``α`` (:func:`candidate_level`).

The frequency is then fitted between bins (:func:`fit_frequency`) with its Cramér–Rao σ
(:func:`frequency_crb`), and a tag must be *consistent* (:func:`vlcsim.detect._decide_cfar`):

- its fitted frequency lies within the tolerance (the tags' clock error) plus 3σ of the candidate
  and nearer to it than to any other candidate — an LED that is not among the candidates is not
  given a neighbour's id;
- its harmonics are no larger than its fundamental (for any pulse train of duty D,
  ``|sin(hπD)| ≤ h·|sin(πD)|``, so the h-th harmonic's amplitude ``|sin(hπD)|/h`` never exceeds
  the fundamental's, and the exposure's sinc only lowers it), and no stronger line lies at a
  sub-harmonic of it;
- the line stands above its residual's spectral floor (:func:`spectral_floor`): broadband
  structure along the rows (a mains or dimmer waveform, a lit edge) is not a tag;
- its bands are straight across the blob (:func:`column_coherence`): a rolling shutter's bands
  lie along the sensor rows, so every column strip sees the same band phase, while a textured
  bright surface (a doorway, a poster) has a phase that varies from strip to strip.

Written by hand (numpy least squares, scipy's F and χ² distributions): no maintained library
offers a nuisance-regressor tone test on a profile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.special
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

#: A square wave's harmonics up to this order (folded by the row sampling) are left out of the
#: spectral floor: they are the tag's own lines, not broadband structure.
FLOOR_HARMONICS = 7

#: Fewest periodogram bins a spectral floor is estimated from (else there is no floor check).
FLOOR_MIN_BINS = 8

#: Level of the check that a line stands above its residual's spectral floor (per candidate):
#: a check of structure, not the stated false-alarm rate (that is the main test's).
FLOOR_LEVEL = 1e-2

#: Level of the coherence test: a tag whose bands are straight is vetoed this rarely.
COHERENCE_LEVEL = 1e-3

#: The in-phase share of the strips' tone power below which an incoherent region is vetoed.
MIN_COHERENCE = 0.8


@dataclass(frozen=True)
class ToneFit:
    """Least-squares fit of one candidate tone (see module doc).

    ``statistic`` is F, ``p_value`` its single-candidate false-alarm probability,
    ``amplitude`` the fundamental's amplitude at the envelope's peak (profile units) and
    ``phase_rad`` its phase (of ``cos(2πνn + φ)``), ``coefficients`` (α₁, β₁), ``covariance``
    their 2×2 covariance, ``harmonic_amplitudes`` the 2nd, 3rd… amplitudes fitted,
    ``residual_variance`` RSS₁/(N − p₁), ``noise_variance`` the noise variance per row the test
    used (the residual's, or the column strips' estimate) with ``dof`` degrees of freedom,
    ``samples`` = N, ``floor_p_value`` the same test against the residual's spectral floor
    (:func:`spectral_floor`; ``None`` where not computed, or too short a profile to have one).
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
    floor_p_value: float | None = None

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


def harmonic_orders(nu: float, harmonics: int = NUISANCE_HARMONICS) -> list[int]:
    """The nuisance harmonic orders 2…``harmonics`` of ``nu`` below :data:`HARMONIC_CEILING`."""
    return [h for h in range(2, harmonics + 1) if h * nu < HARMONIC_CEILING]


def _f_sf(stat: float, dof: int) -> float:
    return float(scipy.special.fdtrc(2, dof, max(stat, 0.0)))


def tone_columns(samples: int, nu: float, orders) -> np.ndarray:
    """(N, 2·len(orders)) columns cos(2πhνn), sin(2πhνn) for h in ``orders``."""
    w = 2.0 * np.pi * nu * np.outer(np.arange(samples, dtype=np.float64), orders)
    t = np.empty((samples, 2 * len(orders)))
    t[:, 0::2], t[:, 1::2] = np.cos(w), np.sin(w)
    return t


class ToneModel:
    """Tone fits on one profile ``y`` with one nuisance design ``base`` (N, q).

    The nuisance is projected out once (an orthonormal basis of ``base``'s columns, by QR) and
    the envelope found once; each fit then solves only for the tones (Frisch–Waugh–Lovell: the
    same coefficients, residuals and covariances as the full design).
    """

    def __init__(self, profile, base, *, harmonics: int = NUISANCE_HARMONICS):
        y = np.asarray(profile, dtype=np.float64)
        if y.ndim != 1:
            raise ParameterError("profile", f"array of shape {y.shape}", "a 1-D row profile")
        q, r = np.linalg.qr(np.asarray(base, dtype=np.float64))
        diag = np.abs(np.diag(r))
        self.basis = q[:, diag > diag.max() * 1e-10]  # columns a degenerate one adds nothing to
        self.y, self.samples, self.harmonics = y, y.size, harmonics
        self.y_residual = y - self.basis @ (self.basis.T @ y)
        fit = y - self.y_residual
        peak = float(fit.max())
        # A light's fit may overshoot below zero on dark rows at the region's ends; a profile
        # whose light was removed (high-pass, subtraction) has a mean near zero: no envelope.
        level = float(fit.mean())
        lit = level > 5 * float(np.std(self.y_residual)) / np.sqrt(y.size)  # a light, not ~0
        self.envelope = (np.clip(fit, 0.0, None) / peak if lit and fit.min() >= -0.25 * peak
                         else np.ones_like(fit))
        self.rank = self.basis.shape[1]
        self._last = self._solved = None

    def orders(self, nu: float) -> list[int]:
        """The nuisance harmonics at ``nu``: :func:`harmonic_orders`, less the highest ones
        where the profile is too short to leave two degrees of freedom with them."""
        orders = harmonic_orders(nu, self.harmonics)
        while orders and self.samples - self.rank - 2 * (len(orders) + 1) < 2:
            orders = orders[:-1]
        return orders

    def _tones(self, nu: float, orders, raw=None) -> np.ndarray:
        """Envelope-weighted cos/sin columns at ``h·nu`` (h in ``orders``), nuisance removed
        (``raw``: those columns before both, from :func:`tone_columns`). The last ν's columns
        are kept: a candidate is fitted twice (against each noise estimate)."""
        key = (nu, None if orders is None else tuple(orders))
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        t = tone_columns(self.samples, nu, orders) if raw is None else raw
        t = t * self.envelope[:, None]
        t -= self.basis @ (self.basis.T @ t)
        self._last = (key, t)
        self._solved = None
        return t

    def _solve(self, x):
        """Tone coefficients and their inverse Gram matrix for the residualized columns ``x``
        (normal equations: ``x`` has at most a few columns; a degenerate pair, e.g. at ν → 0,
        falls back to least squares); the last solution is kept with the last columns."""
        if self._solved is not None and self._solved[0] is x:
            return self._solved[1]
        self._solved = (x, self._normal_equations(x))
        return self._solved[1]

    def _normal_equations(self, x):
        gram, rhs = x.T @ x, x.T @ self.y_residual
        try:
            inverse = np.linalg.inv(gram)
        except np.linalg.LinAlgError:
            coef, *_ = np.linalg.lstsq(x, self.y_residual, rcond=None)
            return coef, np.full(gram.shape, np.inf)
        return inverse @ rhs, inverse

    def residual_variance(self, nu: float) -> float:
        """RSS₁/(N − p₁) of the full model at ``nu`` (the frequency fit's objective)."""
        x = self._tones(nu, self.orders(nu) + [1])
        coef, _ = self._solve(x)
        r = self.y_residual - x @ coef
        return float(r @ r) / max(self.samples - self.rank - x.shape[1], 1)

    def fit(self, nu: float, *, noise=None, floor: bool = True) -> ToneFit:
        """The test at ``nu`` (cycles/row); ``noise = (variance, dof)`` replaces the residual's
        noise estimate; ``floor`` also tests against the residual's spectral floor."""
        nu = check_range("cycles_per_row", nu, 0.0, 0.5, low_open=True, high_open=True)
        orders = self.orders(nu)
        x = self._tones(nu, orders + [1])
        dof = self.samples - self.rank - x.shape[1]
        if dof < 2:
            raise ParameterError("profile", f"{self.samples} rows", "more rows than the "
                                 f"{self.rank + x.shape[1]} parameters of the tone model")
        yr = self.y_residual
        coef, inverse = self._solve(x)
        r1 = yr - x @ coef
        rss1 = float(r1 @ r1)
        # The fundamental's extra sum of squares given the harmonics: β'·V⁻¹·β with V its block
        # of the inverse Gram matrix (the partitioned form of RSS₀ − RSS₁).
        block = inverse[-2:, -2:]
        fund = coef[-2:]
        try:
            extra = float(fund @ np.linalg.solve(block, fund))
        except np.linalg.LinAlgError:
            extra = 0.0
        residual = rss1 / dof
        sigma2, dof = (residual, dof) if noise is None else (float(noise[0]), int(noise[1]))
        stat = extra / 2 / max(sigma2, 1e-300)
        floor_p = None
        if floor:
            floor_noise = spectral_floor(r1, [nu * h for h in range(1, FLOOR_HARMONICS + 1)],
                                         skip_bins=self.rank)
            if floor_noise is not None:
                floor_p = _f_sf(extra / 2 / max(floor_noise[0], 1e-300), floor_noise[1])
        a, b = float(coef[-2]), float(coef[-1])
        harm = coef[:-2].reshape(-1, 2)
        return ToneFit(cycles_per_row=nu, statistic=float(stat), p_value=_f_sf(stat, dof),
                       amplitude=float(np.hypot(a, b)), phase_rad=float(np.arctan2(-b, a)),
                       coefficients=(a, b), covariance=sigma2 * block,
                       harmonic_amplitudes=tuple(float(v) for v in np.hypot(harm[:, 0],
                                                                             harm[:, 1])),
                       residual_variance=float(residual), noise_variance=float(sigma2),
                       dof=int(dof), samples=self.samples, floor_p_value=floor_p)


def tone_test(profile, *, cycles_per_row: float, degree: int = 3,
              harmonics: int = NUISANCE_HARMONICS, base=None, noise=None) -> ToneFit:
    """The F test of a tone at ``cycles_per_row`` in ``profile`` (see module doc).

    ``base`` (N, q) replaces the polynomial design of ``degree`` (:func:`nuisance`);
    ``noise = (variance, dof)`` replaces the residual's noise estimate (:func:`strip_noise`).
    Callers that test many candidates on one profile build one :class:`ToneModel`.
    """
    y = np.asarray(profile, dtype=np.float64)
    design = nuisance(y.size, degree=degree) if base is None else base
    return ToneModel(y, design, harmonics=harmonics).fit(cycles_per_row, noise=noise)


def spectral_floor(residual, lines_cycles, *, skip_bins: int) -> tuple[float, int] | None:
    """Noise variance per row from the median of a residual's periodogram, and its equivalent
    degrees of freedom (for the F distribution of a test against it); ``None`` where fewer than
    :data:`FLOOR_MIN_BINS` bins remain (a blob of a few dozen rows has no floor to speak of).

    For white noise of variance σ² the ordinates ``|R_k|²`` are σ²N·χ²₂/2 and their median is
    σ²N·ln 2, so ``median/(N ln 2)`` estimates σ²; a few unmodelled lines do not move it (as in
    Eq. 3.6's floor, :func:`.spectrum.noise_power`). The bins the fit suppressed are left out:
    the first ``skip_bins`` (the nuisance) and those within one bin of the fitted lines. The
    median of M exponentials has a relative variance ≈ 1/(M·ln²2), that of a χ²_d/d 2/d, hence
    d ≈ 2M·ln²2."""
    r = np.asarray(residual, dtype=np.float64)
    n = r.size
    power = np.abs(np.fft.rfft(r)) ** 2
    k = np.arange(power.size)
    keep = (k >= max(skip_bins, 1)) & (k < n / 2)
    for nu in np.atleast_1d(lines_cycles):
        keep &= np.abs(k - fold(nu) * n) > 1.0
    m = int(keep.sum())
    if m < FLOOR_MIN_BINS:
        return None
    return float(np.median(power[keep]) / (n * np.log(2.0))), max(2, int(2 * m * np.log(2.0) ** 2))


def strip_noise(strips, weights, *, cycles_per_row: float) -> tuple[float, int] | None:
    """The noise variance per row of a region's profile ``Σ_k ω_k·y_k`` from what its column
    strips do not share, and its degrees of freedom; ``None`` with < 2 strips.

    ``strips`` are the strips' :class:`ToneModel` (each with its own nuisance: its polynomial and
    outline). A tag's bands, their aliased harmonics and the light's shape along the rows are the
    same in every strip up to a gain; noise (and a texture) is not. Each strip's residual after
    its tone fit at ``cycles_per_row`` has the residuals' common part (their weighted mean,
    scaled per strip) removed, and what remains estimates the pixel noise: with strip ``k`` the
    mean of ``w_k`` columns (``weights`` ∝ ``w_k``, var(``y_k``) = σ²/w_k), var(profile) =
    σ²·Σω_k²/w_k with ``ω_k = w_k/Σw``. Exact in expectation for white noise.
    """
    w = np.asarray(weights, dtype=np.float64)
    if len(strips) < 2:
        return None
    nu = float(cycles_per_row)
    residuals, params = [], []
    raw = tone_columns(strips[0].samples, nu, strips[0].orders(nu) + [1])
    for model in strips:
        x = model._tones(nu, None, raw)
        coef, _ = model._solve(x)
        residuals.append(model.y_residual - x @ coef)
        params.append(model.rank + x.shape[1])
    r = np.asarray(residuals)
    k, n = r.shape
    common = (w[:, None] * r).sum(axis=0) / w.sum()
    gains = r @ common / max(float(common @ common), 1e-300)
    e = r - gains[:, None] * common
    # Degrees of freedom: the strips' residuals, less the common residual (it spans the
    # residual space of one strip) and one gain per strip but the first.
    dof = sum(n - p for p in params) - (n - min(params)) - (k - 1)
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


def fit_frequency(model: ToneModel, *, cycles_per_row: float, span_cycles: float,
                  noise=None) -> ToneFit:
    """The tone fit at the least-squares frequency of the line that the candidate
    ``cycles_per_row`` sees within ``± span_cycles``; ``noise`` as in :meth:`ToneModel.fit` for
    the returned fit.

    Two starts, each refined by bounded Brent on the full model's residual variance within half
    a bin: the strongest line of the envelope-weighted, nuisance-free profile's periodogram over
    the span (an 8× zero-padded FFT: a line at another frequency that leaks into the candidate
    is found where it is) and the candidate itself; the one with the smaller residual is kept.
    On a blob of a few periods the nuisance (the outline, the detrend) and the envelope take
    part of the tone, so the periodogram's peak can sit a bin away from the least-squares line
    (a 23-row, 2.8-period blob of the benchmark population: 0.086 cycles/row and a residual
    variance 5× the one at 0.126, the tag's 0.123): the periodogram alone lost it."""
    n = model.samples
    lo = max(cycles_per_row - span_cycles, 0.5 / n)
    hi = min(cycles_per_row + span_cycles, 0.5 - 0.5 / n)
    grid = np.fft.rfftfreq(8 * n)
    inside = np.flatnonzero((grid >= lo) & (grid <= hi))
    if not hi > lo or inside.size == 0:
        return model.fit(cycles_per_row, noise=noise)
    power = np.abs(np.fft.rfft(model.y_residual * model.envelope, 8 * n)[inside]) ** 2
    peak = float(grid[inside[int(np.argmax(power))]])
    best = []
    for start in (peak, min(max(cycles_per_row, lo), hi)):
        a, b = max(lo, start - 0.5 / n), min(hi, start + 0.5 / n)
        x = scipy.optimize.minimize_scalar(model.residual_variance, bounds=(a, b),
                                           method="bounded", options={"xatol": 1e-4 / n}).x
        best.append((model.residual_variance(float(x)), float(x)))
    return model.fit(min(best)[1], noise=noise)


@dataclass(frozen=True)
class Coherence:
    """Band-phase coherence across ``strips`` column strips: ``in_phase_share`` is the share of
    the strips' (noise-normalised) tone power in phase with the whole blob's (1: straight bands;
    about ½ for phases at random), ``p_value`` the probability of a quadrature scatter this large
    if the bands were straight (χ² with strips − 1 degrees of freedom)."""

    strips: int
    in_phase_share: float
    p_value: float


def column_coherence(strips, *, cycles_per_row: float, phase_rad: float) -> Coherence | None:
    """The coherence of the band phase over the strips' :class:`ToneModel` (see module doc).

    Each strip's tone ``a_k`` is fitted; its component in quadrature with the whole blob's
    phase, ``q_k``, is noise if the bands are straight, with the variance its fit gives, so
    ``Q = Σ q_k²/var(q_k) ~ χ²(K − 1)``. ``None`` with < 3 usable strips.
    """
    # (cos, sin) coefficients of cos(2πνn + φ) are (cos φ, −sin φ): in phase along u, quadrature v.
    u = np.array([np.cos(phase_rad), -np.sin(phase_rad)])
    v = np.array([np.sin(phase_rad), np.cos(phase_rad)])
    q_norm, r_norm = [], []
    for model in strips:
        if np.ptp(model.y) <= 0:
            continue
        fit = model.fit(cycles_per_row, floor=False)
        c = np.asarray(fit.coefficients)
        if not np.all(np.isfinite(fit.covariance)):
            continue  # a degenerate strip (no light in it)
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
                     p_value=float(scipy.special.chdtrc(k - 1, q)))
