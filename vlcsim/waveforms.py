"""LED modulation waveforms m(t) ∈ [0, 1] with exact window means (closed form, float64).

A rolling-shutter row integrates the LED over its exposure window, so what the renderer needs is
``mean(a, b) = (1/(b−a))·∫_a^b m(t) dt``. Every waveform here gives it from its antiderivative,
vectorized over arrays of windows, in float64; ``m = 1`` is the LED's full declared radiance.

Waveforms: :class:`Square` (PWM, optional linear rise/fall), :class:`OOK` (bit sequence, optionally
Manchester coded, repeated as a packet), :class:`FSK` (symbol → frequency), :class:`Sine`,
:class:`Constant`. Foreign lights, never tags (:data:`INTERFERENCE_KINDS`): :class:`PWM` (a
dimmed LED at an unrelated rate), :class:`Mains` (rectified line, 100/120 Hz ripple and its
harmonics), :class:`Fluorescent` (with phosphor persistence), :class:`Triac` (phase-dimmed),
:class:`Display` (PWM backlight × refresh ripple). ``waveform_from_dict`` / ``Waveform.to_dict``
give the declarative form used in scene files and metadata.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import ClassVar

import numpy as np

from vlcsim.errors import (
    ParameterError,
    check_choice,
    check_non_negative,
    check_positive,
    check_range,
)

TWO_PI = 2.0 * np.pi
#: ``kind → class`` of every waveform, filled as the classes are defined (:class:`Waveform`).
WAVEFORMS: dict[str, type] = {}
#: Cycles in a jittered square wave's table of edge displacements (:class:`Square`).
JITTER_CYCLES = 4096


class Waveform:
    """Base class of every waveform: subclasses define ``integral(t)`` = ∫_0^t m, ``value(t)``
    and ``average``, and set ``kind`` (which registers them in :data:`WAVEFORMS`, so that
    :func:`waveform_from_dict` builds them).

    The rest of the package asks a waveform, never its type:

    - ``is_tag``, :attr:`tag_frequency_hz`, :attr:`actual_frequency_hz`: a tag tone is a
      candidate of the detector at its channel ``tag_frequency_hz`` (the chain, sweeps, datasets);
    - :attr:`rates_hz`: the rates the row sampling must resolve (checked against the row Nyquist
      by :func:`vlcsim.render.row_means`);
    - ``tone_parameters``/:meth:`with_tone`: the fields a sweep may set;
    - :meth:`fourier_coefficients`/:attr:`has_series`/``series_harmonics``: the harmonic series
      of the sweep's tone model (:mod:`vlcsim.sweep.tone_model`);
    - ``overrides``/:meth:`from_overrides`: what ``vlcsim render --waveform KIND`` builds.
    """

    kind = ""
    #: A tag tone: a periodic wave at ``frequency_hz`` the detector is given as a candidate.
    is_tag = False
    #: A foreign light (:data:`INTERFERENCE_KINDS`): never a tag.
    foreign = False
    #: Fields a sweep may set on this waveform (:meth:`with_tone`).
    tone_parameters: tuple[str, ...] = ()
    #: Command-line overrides this kind reads (:meth:`from_overrides`); None: not a CLI choice.
    overrides: tuple[str, ...] | None = None
    #: Highest harmonic of the series (None: unbounded; see :meth:`fourier_coefficients`).
    series_harmonics: int | None = None
    #: List-valued fields and their element type, given in a scene's XML as strings:
    #: ``"1, 0, 1"`` (or binary digits without commas, ``"1011"``, for an ``int`` field).
    list_fields: ClassVar[dict] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        kind = cls.__dict__.get("kind")
        if kind:
            if kind in WAVEFORMS and WAVEFORMS[kind].__qualname__ != cls.__qualname__:
                raise ValueError(f"waveform kind {kind!r} is already {WAVEFORMS[kind].__name__}")
            WAVEFORMS[kind] = cls

    def integral(self, t_s) -> np.ndarray:
        """∫_0^t m(t') dt' (s), float64, vectorized."""
        raise NotImplementedError

    def value(self, t_s) -> np.ndarray:
        """Instantaneous level m(t) ∈ [0, 1], float64, vectorized."""
        raise NotImplementedError

    def mean(self, t_start_s, t_end_s) -> np.ndarray:
        """Exact mean of m over ``[t_start_s, t_end_s]`` (arrays broadcast); m(t) if empty."""
        a = np.asarray(t_start_s, dtype=np.float64)
        b = np.asarray(t_end_s, dtype=np.float64)
        width = b - a
        if np.any(width < 0):
            raise ParameterError("t_end_s", "a value before t_start_s", "t_end_s >= t_start_s")
        with np.errstate(invalid="ignore", divide="ignore"):
            out = self._integral_between(a, b) / width
        return np.where(width > 0, out, self.value(a))

    def _integral_between(self, a, b):
        return self.integral(b) - self.integral(a)

    @property
    def average(self) -> float:
        """Long-term mean level (the DC value)."""
        raise NotImplementedError

    @property
    def tag_frequency_hz(self) -> float | None:
        """The detector's candidate (Hz) of a tag (``frequency_hz``), None for other waveforms."""
        return float(self.frequency_hz) if self.is_tag else None

    @property
    def actual_frequency_hz(self) -> float | None:
        """The frequency a tag runs at (Hz): :attr:`tag_frequency_hz` unless its oscillator is
        off the channel."""
        return self.tag_frequency_hz

    @property
    def rates_hz(self) -> tuple[tuple[str, float], ...]:
        """``(name, Hz)`` pairs the rows must resolve (below the row Nyquist): a tag's channel, a
        data waveform's symbol and tone rates; none for lights that may alias (foreign, constant)."""
        f = self.tag_frequency_hz
        return () if f is None else (("frequency_hz", f),)

    def with_tone(self, **changes) -> Waveform:
        """A copy with ``changes`` (names of ``tone_parameters``) set, validated again."""
        for name in changes:
            if name not in self.tone_parameters:
                raise ParameterError(name, changes[name], f"a parameter of a '{self.kind}' "
                                     "waveform a sweep may set: "
                                     + (", ".join(self.tone_parameters) or "none"))
        return replace(self, **changes)

    @property
    def has_series(self) -> bool:
        """Whether :meth:`fourier_coefficients` describes the waveform."""
        return False

    def fourier_coefficients(self, n) -> np.ndarray:
        """``C_n`` (complex, n ≥ 1) of one period ``g(u)``, ``m(t) = g(f·t + phase_rad/2π)``
        with ``f`` = :attr:`actual_frequency_hz`; a TypeError without a series (:attr:`has_series`).

        The tone model's truncation bound assumes ``g`` varies by at most 2 per period (one rise
        and one fall), as every tag here does."""
        raise TypeError(f"no harmonic model for a {type(self).__name__} waveform")

    @classmethod
    def from_overrides(cls, previous: Waveform, led_id: str, **values) -> Waveform:
        """This kind replacing LED ``led_id``'s ``previous`` waveform for ``vlcsim render``:
        ``values`` holds the overrides of ``overrides`` (None where not given)."""
        raise ParameterError("--waveform", cls.kind, "a waveform kind the command line sets: "
                             + ", ".join(cli_kinds()))

    def to_dict(self) -> dict:
        """Declarative form: ``{"kind": …, parameters…}``; inverse of :func:`waveform_from_dict`."""
        d = {"kind": self.kind, **asdict(self)}
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


class _PeriodicPiecewiseLinear(Waveform):
    """A periodic waveform that is piecewise linear within one period.

    Subclasses provide ``_period_s``, ``_phase_cycles`` and the breakpoints ``_u`` (fractions of a
    period, 0 … 1, non-decreasing; repeated values make jumps) with levels ``_v``.
    """

    def _setup(self, period_s: float, phase_cycles: float, u, v):
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        seg = np.diff(u)
        derived = {
            "_period_s": float(period_s), "_phase_cycles": float(phase_cycles) % 1.0, "_u": u,
            "_v": v, "_cum": np.concatenate([[0.0], np.cumsum(seg * (v[:-1] + v[1:]) / 2)]),
            "_slope": np.divide(np.diff(v), seg, out=np.zeros_like(seg), where=seg > 0)}
        for name, value in derived.items():  # the subclasses are frozen dataclasses
            object.__setattr__(self, name, value)

    def _cycle_integral(self, frac):
        """∫_0^frac of one period (in cycles·level), frac ∈ [0, 1)."""
        j = np.clip(np.searchsorted(self._u, frac, side="right") - 1, 0, len(self._u) - 2)
        du = frac - self._u[j]
        return self._cum[j] + du * self._v[j] + 0.5 * du * du * self._slope[j]

    def _cycles(self, t_s):
        x = np.asarray(t_s, dtype=np.float64) / self._period_s + self._phase_cycles
        whole = np.floor(x)
        return whole, x - whole

    def _integral_between(self, a, b):
        # Whole cycles are counted exactly as integers: no cancellation for large t.
        wa, fa = self._cycles(a)
        wb, fb = self._cycles(b)
        cycles = (wb - wa) * self._cum[-1] + self._cycle_integral(fb) - self._cycle_integral(fa)
        return self._period_s * cycles

    def integral(self, t_s):
        return self._integral_between(np.zeros_like(np.asarray(t_s, dtype=np.float64)), t_s)

    def value(self, t_s):
        _, frac = self._cycles(t_s)
        j = np.clip(np.searchsorted(self._u, frac, side="right") - 1, 0, len(self._u) - 2)
        return self._v[j] + (frac - self._u[j]) * self._slope[j]

    @property
    def average(self) -> float:
        return float(self._cum[-1])

    def _piecewise_coefficients(self, n) -> np.ndarray:
        """``C_n`` (complex, n ≥ 1) of one period through the breakpoints ``_u``/``_v``: each
        linear piece ``v_a + s·(u − a)`` integrated against ``e^{−i2πnu}`` in closed form."""
        k = 2 * np.pi * np.asarray(n, dtype=np.float64)[:, None]
        a, b, va = self._u[:-1], self._u[1:], self._v[:-1]
        width = b - a
        ea, eb = np.exp(-1j * k * a), np.exp(-1j * k * b)
        pieces = (va * (eb - ea) / (-1j * k)
                  + self._slope * (width * eb / (-1j * k) + (eb - ea) / k**2))
        return pieces.sum(axis=1)


@dataclass(frozen=True)
class Square(_PeriodicPiecewiseLinear):
    """Square wave / PWM: on for ``duty`` of each period, starting at phase ``phase_rad``.

    ``rise_s``/``fall_s`` model the LED's finite switching as linear ramps that start at the on/off
    edges (rise within the on-time, fall after it). The on-edge is at ``t = −phase_rad/(2π f)``.

    ``frequency_error`` is the tag oscillator's relative offset: the LED runs at
    ``frequency_hz·(1 + frequency_error)`` (|error| ≤ 0.1) while ``frequency_hz`` stays its
    channel, the candidate :func:`tag_frequencies` gives the detector.

    ``jitter_s`` is the driver's edge timing jitter: every on- and off-edge is displaced by its
    own draw from N(0, jitter_s²) (clipped at ±0.45·min(duty, 1 − duty) periods, so the edges
    keep their order), from a table of :data:`JITTER_CYCLES` cycles per edge kind drawn with
    ``numpy.random.default_rng(jitter_seed)`` and repeated.

    ``rise_tau_s``/``fall_tau_s`` are first-order (RC) edges: the LED's light follows its drive
    ``d(t)`` as ``dm/dt = (d − m)/τ`` (τ_rise while driven on, τ_fall while off), so each edge
    relaxes as ``1 − (1 − m₀)e^{−t/τ}`` / ``m₀e^{−t/τ}`` from the level the previous one left, in
    periodic steady state. ``slow_fraction`` η of the light does so and the rest switches at the
    edges (a fast edge with a slow tail, as a driver whose output capacitance discharges through
    the LED): ``m = (1 − η)·d + η·m_RC``; 1 (default) is a plain first-order edge. Jitter and
    first-order edges exclude the linear ``rise_s``/``fall_s``. The window mean stays exact with
    either: per cycle of the table the edge levels follow a
    linear recursion (solved once, two passes for the steady state), the on-time before cycle k is
    a prefix sum (whole tables counted as integers) and within a cycle it is the closed-form
    integral of the exponentials.
    """

    frequency_hz: float
    duty: float = 0.5
    phase_rad: float = 0.0
    rise_s: float = 0.0
    fall_s: float = 0.0
    frequency_error: float = 0.0
    jitter_s: float = 0.0
    jitter_seed: int = 0
    rise_tau_s: float = 0.0
    fall_tau_s: float = 0.0
    slow_fraction: float = 1.0
    kind = "square"
    is_tag = True
    tone_parameters = ("frequency_hz", "duty", "phase_rad")
    overrides = ("frequency_hz", "duty")

    def __post_init__(self):
        check_positive("frequency_hz", self.frequency_hz, "Hz")
        f = self.frequency_hz * (1 + check_range("frequency_error", self.frequency_error, -0.1, 0.1))
        d = check_range("duty", self.duty, 0.0, 1.0, low_open=True, high_open=True)
        rise = check_non_negative("rise_s", self.rise_s, "s") * f
        fall = check_non_negative("fall_s", self.fall_s, "s") * f
        if rise > d:
            raise ParameterError("rise_s", self.rise_s, f"a value in [0, {d / f:g}] s (the on-time)")
        if d + fall > 1:
            raise ParameterError("fall_s", self.fall_s,
                                 f"a value in [0, {(1 - d) / f:g}] s (the off-time)")
        self._setup(1.0 / f, float(self.phase_rad) / TWO_PI,
                    [0.0, rise, d, d + fall, 1.0], [0.0, 1.0, 1.0, 0.0, 0.0])
        jitter = check_non_negative("jitter_s", self.jitter_s, "s")
        taus = (check_non_negative("rise_tau_s", self.rise_tau_s, "s") * f,
                check_non_negative("fall_tau_s", self.fall_tau_s, "s") * f)
        if jitter or any(taus):
            if rise or fall:
                raise ParameterError("jitter_s/rise_tau_s/fall_tau_s", (jitter, *taus),
                                     "0 with the linear rise_s/fall_s")
            eta = check_range("slow_fraction", self.slow_fraction, 0.0, 1.0)
            object.__setattr__(self, "_cycles_table", _cycle_table(d, jitter * f, taus,
                                                                   int(self.jitter_seed), eta))

    def _table_position(self, t_s):
        """(table index, table repetition, fraction of the cycle) of each time (cycles start
        half an off-time before the nominal on-edge)."""
        x = np.asarray(t_s, dtype=np.float64) / self._period_s + self._phase_cycles \
            + (1 - self.duty) / 2
        k = np.floor(x)
        return (k % JITTER_CYCLES).astype(np.int64), np.floor(k / JITTER_CYCLES), x - k

    def _integral_between(self, a, b):
        table = getattr(self, "_cycles_table", None)
        if table is None:
            return super()._integral_between(a, b)
        ja, qa, ua = self._table_position(a)
        jb, qb, ub = self._table_position(b)
        cum = table["cum"]
        whole = (qb - qa) * cum[-1] + cum[jb] - cum[ja]
        out = self._period_s * (whole + _within_cycle(table, jb, ub) - _within_cycle(table, ja, ua))
        # 0 ≤ m ≤ 1: clip the rounding of the differences of large prefix sums
        return np.clip(out, 0.0, np.asarray(b, np.float64) - np.asarray(a, np.float64))

    def integral(self, t_s):
        return self._integral_between(np.zeros_like(np.asarray(t_s, dtype=np.float64)), t_s)

    def value(self, t_s):
        table = getattr(self, "_cycles_table", None)
        if table is None:
            return super().value(t_s)
        j, _, u = self._table_position(t_s)
        return _level(table, j, u)

    @property
    def average(self) -> float:
        table = getattr(self, "_cycles_table", None)
        return float(self._cum[-1]) if table is None else float(table["cum"][-1] / JITTER_CYCLES)

    @property
    def actual_frequency_hz(self) -> float:
        """``frequency_hz·(1 + frequency_error)`` (Hz)."""
        return float(self.frequency_hz) * (1.0 + float(self.frequency_error))

    @property
    def has_series(self) -> bool:
        """True but with edge jitter or first-order edges (their means come from the table)."""
        return getattr(self, "_cycles_table", None) is None

    def fourier_coefficients(self, n) -> np.ndarray:
        """The trapezoid ``0 → 1`` over the rise ``[0, ρ]``, on until ``D``, ``1 → 0`` over the
        fall ``[D, D + φ]`` (``ρ = rise_s·f``, ``φ = fall_s·f``)."""
        if not self.has_series:
            raise TypeError("no harmonic model for a Square waveform with edge jitter or "
                            "first-order edges")
        return self._piecewise_coefficients(n)

    @classmethod
    def from_overrides(cls, previous, led_id, *, frequency_hz=None, duty=None, **_) -> Square:
        """At ``frequency_hz`` (else the previous tag's), ``duty`` (else the previous one's or
        0.5), the previous phase."""
        f = frequency_hz if frequency_hz is not None else previous.tag_frequency_hz
        if f is None:
            raise ParameterError("--frequency-hz", None, f"a frequency for LED {led_id}")
        return cls(f, duty=duty if duty is not None else getattr(previous, "duty", 0.5),
                   phase_rad=getattr(previous, "phase_rad", 0.0))

    def to_dict(self) -> dict:
        d = super().to_dict()
        if not self.frequency_error:
            del d["frequency_error"]  # the declarative form of an exact tag is unchanged
        if not self.jitter_s:
            del d["jitter_s"], d["jitter_seed"]
        for name in ("rise_tau_s", "fall_tau_s"):
            if not d[name]:
                del d[name]
        if d["slow_fraction"] == 1.0:
            del d["slow_fraction"]
        return d


def _decay(x, tau):
    """``e^{−x/τ}`` (x ≥ 0, in cycles), with τ = 0 a step: 1 at x = 0, else 0."""
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        return np.exp(-x / tau) if tau > 0 else (np.asarray(x) <= 0).astype(np.float64)


def _relax(x, tau):
    """``∫_0^x e^{−x'/τ} dx' = τ(1 − e^{−x/τ})`` (cycles), 0 for τ = 0."""
    return tau * (1 - _decay(x, tau)) if tau > 0 else np.zeros_like(np.asarray(x, np.float64))


def _cycle_table(duty: float, jitter_cycles: float, taus: tuple, seed: int,
                 slow_fraction: float = 1.0) -> dict:
    """Per table cycle: on-interval ``[start, end]`` (cycles), the RC part's levels at the cycle
    start ``c``, the on-edge ``a`` and the off-edge ``b``, the slow fraction ``eta``, and the
    prefix sums ``cum`` of the cycles' integrals (see :class:`Square`)."""
    n = JITTER_CYCLES
    lim = 0.45 * min(duty, 1 - duty)
    if jitter_cycles > 0:
        on, off = np.clip(np.random.default_rng(seed).normal(0.0, jitter_cycles, (2, n)), -lim, lim)
    else:
        on = off = np.zeros(n)
    start, end = (1 - duty) / 2 + on, (1 + duty) / 2 + off
    tau_r, tau_f = taus
    keep_off_head, keep_on, keep_off_tail = (_decay(start, tau_f), _decay(end - start, tau_r),
                                             _decay(1 - end, tau_f))
    c = np.empty(n)
    level = 0.0
    for _ in range(2):  # the recursion forgets its start within a cycle: two passes = steady state
        for j in range(n):
            c[j] = level
            a = level * keep_off_head[j]
            level = (1 - (1 - a) * keep_on[j]) * keep_off_tail[j]
    a = c * keep_off_head
    b = 1 - (1 - a) * keep_on
    table = {"start": start, "end": end, "c": c, "a": a, "b": b, "tau_r": tau_r, "tau_f": tau_f,
             "eta": slow_fraction}
    total = _within_cycle(table, np.arange(n), np.ones(n))
    table["cum"] = np.concatenate([[0.0], np.cumsum(total)])
    return table


def _within_cycle(t: dict, j, u):
    """∫ of the level from the start of table cycle ``j`` to fraction ``u`` (cycles)."""
    s, e = t["start"][j], t["end"][j]
    head = t["c"][j] * _relax(np.clip(u, 0, s), t["tau_f"])
    on = np.clip(u, s, e) - s
    body = on - (1 - t["a"][j]) * _relax(on, t["tau_r"])
    tail = t["b"][j] * _relax(np.clip(u, e, None) - e, t["tau_f"])
    return (1 - t["eta"]) * on + t["eta"] * (head + body + tail)


def _level(t: dict, j, u):
    """The level at fraction ``u`` of table cycle ``j``."""
    s, e = t["start"][j], t["end"][j]
    rc = np.where(u < s, t["c"][j] * _decay(np.maximum(u, 0), t["tau_f"]),
                  np.where(u < e, 1 - (1 - t["a"][j]) * _decay(np.maximum(u - s, 0), t["tau_r"]),
                           t["b"][j] * _decay(np.maximum(u - e, 0), t["tau_f"])))
    return (1 - t["eta"]) * ((u >= s) & (u < e)) + t["eta"] * rc


@dataclass(frozen=True)
class OOK(_PeriodicPiecewiseLinear):
    """On-off keying of a bit sequence at ``symbol_rate_hz`` bits/s, repeated as a packet.

    With ``manchester=True`` each bit becomes two half-bit chips (IEEE 802.3: 0 → on-off,
    1 → off-on), so the mean level is 0.5 whatever the bits. ``rise_s``/``fall_s`` are linear
    ramps at every chip edge (each at most one chip long).
    """

    bits: tuple
    symbol_rate_hz: float
    manchester: bool = True
    list_fields: ClassVar[dict] = {"bits": int}
    phase_rad: float = 0.0
    rise_s: float = 0.0
    fall_s: float = 0.0
    kind = "ook"
    overrides = ("bits", "symbol_rate_hz")

    def __post_init__(self):
        if isinstance(self.bits, str | bytes) or not all(str(b) in ("0", "1") for b in self.bits) \
                or not len(self.bits):
            raise ParameterError("bits", self.bits, "a non-empty sequence of 0/1")
        bits = tuple(int(b) for b in self.bits)
        object.__setattr__(self, "bits", bits)
        rate = check_positive("symbol_rate_hz", self.symbol_rate_hz, "Hz")
        chips = [c for b in bits for c in ((1 - b, b) if self.manchester else (b,))]
        chip_s = 1.0 / (rate * (2 if self.manchester else 1))
        rise = check_non_negative("rise_s", self.rise_s, "s") / (chip_s * len(chips))
        fall = check_non_negative("fall_s", self.fall_s, "s") / (chip_s * len(chips))
        if max(self.rise_s, self.fall_s) > chip_s:
            raise ParameterError("rise_s/fall_s", max(self.rise_s, self.fall_s),
                                 f"a value in [0, {chip_s:g}] s (one chip)")
        u, v = [0.0], [float(chips[-1])]
        for i, (prev, cur) in enumerate(zip([chips[-1]] + chips[:-1], chips, strict=True)):
            start = i / len(chips)
            ramp = (rise if cur > prev else fall) if cur != prev else 0.0
            u += [start, start + ramp]
            v += [float(prev), float(cur)]
        u.append(1.0)
        v.append(float(chips[-1]))
        self._setup(chip_s * len(chips), float(self.phase_rad) / TWO_PI, u, v)

    @property
    def rates_hz(self):
        return (("symbol_rate_hz", float(self.symbol_rate_hz)),)

    @classmethod
    def from_overrides(cls, previous, led_id, *, bits=None, symbol_rate_hz=None, **_) -> OOK:
        """``bits`` at ``symbol_rate_hz`` (both needed), the previous phase."""
        if not bits or symbol_rate_hz is None:
            raise ParameterError("--bits/--symbol-rate-hz", bits, "both given with --waveform ook")
        return cls(tuple(bits), symbol_rate_hz, phase_rad=getattr(previous, "phase_rad", 0.0))


@dataclass(frozen=True)
class Sine(Waveform):
    """m(t) = ½·(1 + depth·sin(2π f t + phase_rad)), depth ∈ [0, 1]."""

    frequency_hz: float
    phase_rad: float = 0.0
    depth: float = 1.0
    kind = "sine"
    is_tag = True
    tone_parameters = ("frequency_hz", "phase_rad")
    overrides = ("frequency_hz",)
    series_harmonics = 1

    def __post_init__(self):
        check_positive("frequency_hz", self.frequency_hz, "Hz")
        check_range("depth", self.depth, 0.0, 1.0)

    def integral(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        w = TWO_PI * self.frequency_hz
        return 0.5 * t + 0.5 * self.depth * (np.cos(self.phase_rad) - np.cos(w * t + self.phase_rad)) / w

    def _integral_between(self, a, b):
        # cos(x) − cos(y) = −2 sin((x+y)/2) sin((x−y)/2): accurate for short windows.
        w = TWO_PI * self.frequency_hz
        mid = w * (a + b) / 2 + self.phase_rad
        return 0.5 * (b - a) + self.depth * np.sin(mid) * np.sin(w * (b - a) / 2) / w

    def value(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        return 0.5 * (1 + self.depth * np.sin(TWO_PI * self.frequency_hz * t + self.phase_rad))

    @property
    def average(self) -> float:
        return 0.5

    @property
    def has_series(self) -> bool:
        return True

    def fourier_coefficients(self, n) -> np.ndarray:
        """``½(1 + depth·sin 2πu)``: ``C_1 = depth/(4i)``, no other harmonic."""
        return np.where(np.asarray(n, dtype=np.float64) == 1, self.depth / 4j, 0j)

    @classmethod
    def from_overrides(cls, previous, led_id, *, frequency_hz=None, **_) -> Sine:
        """At ``frequency_hz`` (else the previous tag's), the previous phase."""
        f = frequency_hz if frequency_hz is not None else previous.tag_frequency_hz
        if f is None:
            raise ParameterError("--frequency-hz", None, f"a frequency for LED {led_id}")
        return cls(f, phase_rad=getattr(previous, "phase_rad", 0.0))


@dataclass(frozen=True)
class Constant(Waveform):
    """An unmodulated LED at ``level`` ∈ [0, 1]."""

    level: float = 1.0
    kind = "constant"
    overrides = ()

    def __post_init__(self):
        check_range("level", self.level, 0.0, 1.0)

    def integral(self, t_s):
        return self.level * np.asarray(t_s, dtype=np.float64)

    def value(self, t_s):
        return np.full(np.shape(t_s), self.level, dtype=np.float64)

    @property
    def average(self) -> float:
        return float(self.level)

    @classmethod
    def from_overrides(cls, previous, led_id, **_) -> Constant:
        """Full level."""
        return cls()


@dataclass(frozen=True)
class FSK(Waveform):
    """Frequency-shift keying: symbol ``s`` is a square wave at ``frequencies_hz[s]`` for one
    symbol period; the symbol sequence repeats as a packet. Each symbol starts at phase 0.
    """

    symbols: tuple
    symbol_rate_hz: float
    frequencies_hz: tuple
    duty: float = 0.5
    _squares: tuple = field(init=False, repr=False, compare=False)
    kind = "fsk"
    list_fields: ClassVar[dict] = {"symbols": int, "frequencies_hz": float}

    def __post_init__(self):
        freqs = tuple(check_positive("frequencies_hz", f, "Hz") for f in self.frequencies_hz)
        if not freqs:
            raise ParameterError("frequencies_hz", self.frequencies_hz, "a non-empty list")
        symbols = tuple(int(s) for s in self.symbols)
        if not symbols or any(not 0 <= s < len(freqs) for s in symbols):
            raise ParameterError("symbols", self.symbols,
                                 f"a non-empty sequence of integers in [0, {len(freqs) - 1}]")
        check_positive("symbol_rate_hz", self.symbol_rate_hz, "Hz")
        object.__setattr__(self, "symbols", symbols)
        object.__setattr__(self, "frequencies_hz", freqs)
        object.__setattr__(self, "_squares", tuple(Square(f, self.duty) for f in freqs))

    @property
    def rates_hz(self):
        return (("symbol_rate_hz", float(self.symbol_rate_hz)),
                *(("frequencies_hz", f) for f in self.frequencies_hz))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "symbols": list(self.symbols),
                "symbol_rate_hz": self.symbol_rate_hz,
                "frequencies_hz": list(self.frequencies_hz), "duty": self.duty}

    def _symbol_integrals(self, local_s):
        """∫_0^local of each symbol's square wave: array (n_freqs, …)."""
        return np.stack([sq.integral(local_s) for sq in self._squares])

    def integral(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        ts = 1.0 / self.symbol_rate_hz
        sym = np.asarray(self.symbols)
        per_symbol = np.array([sq.integral(ts) for sq in self._squares])[sym]
        cum = np.concatenate([[0.0], np.cumsum(per_symbol)])
        packet = cum[-1]
        k = np.floor(t / ts)
        packets, idx = np.divmod(k, len(sym))
        idx = idx.astype(np.int64)
        local = t - k * ts
        within = np.take_along_axis(self._symbol_integrals(local),
                                    sym[idx][None, ...], axis=0)[0]
        return packets * packet + cum[idx] + within

    def value(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        ts = 1.0 / self.symbol_rate_hz
        k = np.floor(t / ts)
        idx = np.mod(k, len(self.symbols)).astype(np.int64)
        values = np.stack([sq.value(t - k * ts) for sq in self._squares])
        return np.take_along_axis(values, np.asarray(self.symbols)[idx][None, ...], axis=0)[0]

    @property
    def average(self) -> float:
        ts = 1.0 / self.symbol_rate_hz
        return float(sum(self._squares[s].integral(ts) for s in self.symbols) / (ts * len(self.symbols)))


# --- Foreign lights (interference): never tags -------------------------------------------------
# Their rates are named ``*_hz`` other than ``frequency_hz``: they may lie far above a camera's row
# Nyquist (a 20 kHz PWM driver), where row sampling aliases them, and they are no candidates.


@dataclass(frozen=True)
class PWM(_PeriodicPiecewiseLinear):
    """A PWM-dimmed LED that is not a tag: on for ``duty`` of each period at ``pwm_hz``
    (typically 200 Hz – 20 kHz), on-edge at ``t = −phase_rad/(2π·pwm_hz)``."""

    pwm_hz: float
    duty: float = 0.5
    phase_rad: float = 0.0
    kind = "pwm"
    foreign = True

    def __post_init__(self):
        f = check_positive("pwm_hz", self.pwm_hz, "Hz")
        d = check_range("duty", self.duty, 0.0, 1.0, low_open=True, high_open=True)
        self._setup(1.0 / f, float(self.phase_rad) / TWO_PI, [0.0, 0.0, d, d, 1.0],
                    [0.0, 1.0, 1.0, 0.0, 0.0])


@dataclass(frozen=True)
class Mains(Waveform):
    """Mains-driven light: the full-wave rectified line ``|sin(2π f_mains t + phase)|``, optionally
    phase-cut by a triac dimmer and smoothed by the lamp's persistence.

    Within each half cycle (phase ``θ = (2π f_mains t + phase) mod π``) the lamp is driven by
    ``x = sin θ`` for ``θ ≥ cut`` and 0 before (leading-edge dimmer: ``cut_deg`` = firing angle;
    0 = undimmed). The light ``y`` follows ``x`` through a first-order low-pass of time constant
    ``persistence_s`` (phosphor or filament; 0 = none), ``τ·dy/dt = x − y``, in its periodic
    steady state, and ``m = 1 − depth + depth·y`` ∈ [0, 1]. The ripple is at twice the mains
    frequency (100/120 Hz) with all its harmonics.

    Exact window means: with ``a = ωτ`` (ω = 2π f_mains) the steady state in a half cycle is
    ``y = y0·e^{−θ/a}`` before the cut and ``y = y_p(θ) + D·e^{−(θ−cut)/a}`` after it,
    ``y_p = (sin θ − a cos θ)/(1 + a²)``, ``D = y0·e^{−cut/a} − y_p(cut)``, and ``y(π) = y0``
    gives ``y0 = (a/(1 + a²) − y_p(cut)·e^{−(π−cut)/a})/(1 − e^{−π/a})``; their antiderivatives
    are closed forms, and whole half cycles are counted as integers.
    """

    mains_hz: float = 50.0
    depth: float = 1.0
    persistence_s: float = 0.0
    cut_deg: float = 0.0
    phase_rad: float = 0.0
    kind = "mains"
    foreign = True

    def __post_init__(self):
        check_positive("mains_hz", self.mains_hz, "Hz")
        check_range("depth", self.depth, 0.0, 1.0)
        check_non_negative("persistence_s", self.persistence_s, "s")
        check_range("cut_deg", self.cut_deg, 0.0, 180.0, high_open=True)
        a = TWO_PI * self.mains_hz * self.persistence_s
        cut = np.radians(self.cut_deg)
        if a > 0:
            yp_cut = (np.sin(cut) - a * np.cos(cut)) / (1 + a * a)
            y0 = (a / (1 + a * a) - yp_cut * np.exp(-(np.pi - cut) / a)) / -np.expm1(-np.pi / a)
            d = y0 * np.exp(-cut / a) - yp_cut
        else:
            y0 = d = 0.0
        for name, value in {"_a": a, "_cut": cut, "_y0": y0, "_d": d}.items():
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, "_half", float(self._half_integral(np.pi)))

    def _yp_integral(self, theta):
        return (-np.cos(theta) - self._a * np.sin(theta)) / (1 + self._a ** 2)

    def _half_integral(self, theta):
        """∫_0^θ y dθ' within one half cycle, θ ∈ [0, π]."""
        theta = np.asarray(theta, dtype=np.float64)
        a, cut = self._a, self._cut
        after = np.maximum(theta - cut, 0.0)
        if a == 0:
            return np.where(theta > cut, np.cos(cut) - np.cos(np.maximum(theta, cut)), 0.0)
        before = self._y0 * a * -np.expm1(-np.minimum(theta, cut) / a)
        rest = (self._yp_integral(cut + after) - self._yp_integral(cut)
                + self._d * a * -np.expm1(-after / a))
        return before + np.where(theta > cut, rest, 0.0)

    def _halves(self, t_s):
        x = (TWO_PI * self.mains_hz * np.asarray(t_s, dtype=np.float64) + self.phase_rad) / np.pi
        whole = np.floor(x)
        return whole, np.pi * (x - whole)

    def _light_integral_between(self, a, b):
        wa, ta = self._halves(a)
        wb, tb = self._halves(b)
        theta = (wb - wa) * self._half + self._half_integral(tb) - self._half_integral(ta)
        return theta / (TWO_PI * self.mains_hz)  # dθ = ω dt

    def _integral_between(self, a, b):
        return (1 - self.depth) * (b - a) + self.depth * self._light_integral_between(a, b)

    def integral(self, t_s):
        return self._integral_between(np.zeros_like(np.asarray(t_s, dtype=np.float64)), t_s)

    def value(self, t_s):
        _, theta = self._halves(t_s)
        a, cut = self._a, self._cut
        if a == 0:
            y = np.where(theta >= cut, np.sin(theta), 0.0)
        else:
            yp = (np.sin(theta) - a * np.cos(theta)) / (1 + a * a)
            y = np.where(theta < cut, self._y0 * np.exp(-theta / a),
                         yp + self._d * np.exp(-np.maximum(theta - cut, 0.0) / a))
        return 1 - self.depth + self.depth * y

    @property
    def average(self) -> float:
        return float(1 - self.depth + self.depth * self._half / np.pi)


@dataclass(frozen=True)
class Fluorescent(Mains):
    """A fluorescent tube on a magnetic ballast: :class:`Mains` with phosphor persistence
    (default 3 ms: at 50 Hz the light swings between 0.42 and 0.82, mean 2/π)."""

    persistence_s: float = 3e-3
    kind = "fluorescent"


@dataclass(frozen=True)
class Triac(Mains):
    """A phase-dimmed (leading-edge triac) lamp without persistence: :class:`Mains` cut at
    ``cut_deg`` (default 90°: half power) in each half cycle."""

    cut_deg: float = 90.0
    kind = "triac"


@dataclass(frozen=True)
class Display(Waveform):
    """A screen: PWM backlight (``backlight_hz``, ``backlight_duty``, ``phase_rad``) times a
    refresh-rate ripple ``1 − refresh_depth·(1 − cos(2π·refresh_hz·t + refresh_phase_rad))/2``.

    Exact window means: ``m = B·(1 − δ/2) + (δ/2)·B·cos(ω_r t + φ_r)``; ``∫B`` is the PWM's and
    ``∫B·cos`` sums ``∫cos`` over the backlight's on-intervals, a geometric series in closed form
    (``Σ_{m<n} cos(Ωm + β) = sin(nΩ/2)/sin(Ω/2)·cos(β + (n−1)Ω/2)``, Ω = ω_r/backlight_hz).
    """

    refresh_hz: float = 60.0
    backlight_hz: float = 240.0
    backlight_duty: float = 0.5
    refresh_depth: float = 0.1
    phase_rad: float = 0.0
    refresh_phase_rad: float = 0.0
    _pwm: PWM = field(init=False, repr=False, compare=False)
    kind = "display"
    foreign = True

    def __post_init__(self):
        check_positive("refresh_hz", self.refresh_hz, "Hz")
        check_range("refresh_depth", self.refresh_depth, 0.0, 1.0)
        object.__setattr__(self, "_pwm", PWM(self.backlight_hz, self.backlight_duty,
                                             self.phase_rad))

    def to_dict(self) -> dict:
        return {"kind": self.kind, **{k: getattr(self, k) for k in (
            "refresh_hz", "backlight_hz", "backlight_duty", "refresh_depth", "phase_rad",
            "refresh_phase_rad")}}

    def _on_cos_integral(self, t_s):
        """∫_0^t B(s)·cos(ω_r s + φ_r) ds (s)."""
        t_b = 1.0 / self.backlight_hz
        p = self.phase_rad / TWO_PI
        omega = TWO_PI * self.refresh_hz * t_b  # refresh radians per backlight cycle
        psi = self.refresh_phase_rad - omega * p
        d = self.backlight_duty

        def upto(x):  # ∫ over x' ∈ [0, x] (backlight cycles) of 1_on(x')·cos(Ωx' + ψ)
            n = np.floor(x)
            u = x - n
            beta = omega * d / 2 + psi
            half = np.sin(omega / 2)
            if abs(half) < 1e-12:
                whole = n * np.cos(beta)
            else:
                whole = np.sin(n * omega / 2) / half * np.cos(beta + (n - 1) * omega / 2)
            whole = whole * 2 * np.sin(omega * d / 2) / omega
            part = (np.sin(omega * (n + np.minimum(u, d)) + psi) - np.sin(omega * n + psi)) / omega
            return whole + part

        x = np.asarray(t_s, dtype=np.float64) / t_b + p
        return t_b * (upto(x) - upto(np.full_like(x, p)))

    def _integral_between(self, a, b):
        half = self.refresh_depth / 2
        return ((1 - half) * self._pwm._integral_between(a, b)
                + half * (self._on_cos_integral(b) - self._on_cos_integral(a)))

    def integral(self, t_s):
        return self._integral_between(np.zeros_like(np.asarray(t_s, dtype=np.float64)), t_s)

    def value(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        ripple = 1 - self.refresh_depth * (1 - np.cos(TWO_PI * self.refresh_hz * t
                                                      + self.refresh_phase_rad)) / 2
        return self._pwm.value(t) * ripple

    @property
    def average(self) -> float:
        return float(self.backlight_duty * (1 - self.refresh_depth / 2))


#: Waveform kinds of foreign lights: emitters that are never tags.
INTERFERENCE_KINDS = tuple(k for k, c in WAVEFORMS.items() if c.foreign)


def cli_kinds() -> tuple[str, ...]:
    """Kinds ``vlcsim render --waveform`` offers: those with ``overrides`` (:class:`Waveform`)."""
    return tuple(k for k, c in WAVEFORMS.items() if c.overrides is not None)


def waveform_from_dict(spec: dict) -> Waveform:
    """Build a waveform from ``{"kind": name, parameters…}`` (see each class for parameters)."""
    spec = dict(spec)
    kind = check_choice("waveform", spec.pop("kind", None), sorted(WAVEFORMS))
    try:
        return WAVEFORMS[kind](**spec)
    except TypeError as err:
        raise ParameterError("waveform", spec, f"parameters of a '{kind}' waveform ({err})") from None


def is_tag(waveform: Waveform) -> bool:
    """Whether an emitter with this waveform is a tag tone (``Waveform.is_tag``: a square or sine
    wave); foreign lights (:data:`INTERFERENCE_KINDS`), constant lights and data waveforms are not."""
    return bool(waveform.is_tag)


def tag_frequencies(waveforms: dict) -> dict[str, float]:
    """``{led_id: frequency_hz}`` of the LEDs whose waveform is a tag tone (:func:`is_tag`): the
    channel ``frequency_hz``, not an oscillator's offset from it.

    The one definition of a scene's candidate frequencies, used by the chain, sweeps and datasets.
    """
    return {k: w.tag_frequency_hz for k, w in waveforms.items() if w.is_tag}
