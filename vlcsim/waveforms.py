"""LED modulation waveforms m(t) ∈ [0, 1] with exact window means (closed form, float64).

A rolling-shutter row integrates the LED over its exposure window, so what the renderer needs is
``mean(a, b) = (1/(b−a))·∫_a^b m(t) dt``. Every waveform here gives it from its antiderivative,
vectorized over arrays of windows, in float64; ``m = 1`` is the LED's full declared radiance.

Waveforms: :class:`Square` (PWM, optional linear rise/fall), :class:`OOK` (bit sequence, optionally
Manchester coded, repeated as a packet), :class:`FSK` (symbol → frequency), :class:`Sine`,
:class:`Constant`. ``waveform_from_dict`` / ``Waveform.to_dict`` give the declarative form used in
scene files and metadata.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from vlcsim.errors import (
    ParameterError,
    check_choice,
    check_non_negative,
    check_positive,
    check_range,
)

TWO_PI = 2.0 * np.pi


class Waveform:
    """Base class: subclasses define ``integral(t)`` = ∫_0^t m and ``value(t)``."""

    kind = ""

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


@dataclass(frozen=True)
class Square(_PeriodicPiecewiseLinear):
    """Square wave / PWM: on for ``duty`` of each period, starting at phase ``phase_rad``.

    ``rise_s``/``fall_s`` model the LED's finite switching as linear ramps that start at the on/off
    edges (rise within the on-time, fall after it). The on-edge is at ``t = −phase_rad/(2π f)``.
    """

    frequency_hz: float
    duty: float = 0.5
    phase_rad: float = 0.0
    rise_s: float = 0.0
    fall_s: float = 0.0
    kind = "square"

    def __post_init__(self):
        f = check_positive("frequency_hz", self.frequency_hz, "Hz")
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
    phase_rad: float = 0.0
    rise_s: float = 0.0
    fall_s: float = 0.0
    kind = "ook"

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


@dataclass(frozen=True)
class Sine(Waveform):
    """m(t) = ½·(1 + depth·sin(2π f t + phase_rad)), depth ∈ [0, 1]."""

    frequency_hz: float
    phase_rad: float = 0.0
    depth: float = 1.0
    kind = "sine"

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


@dataclass(frozen=True)
class Constant(Waveform):
    """An unmodulated LED at ``level`` ∈ [0, 1]."""

    level: float = 1.0
    kind = "constant"

    def __post_init__(self):
        check_range("level", self.level, 0.0, 1.0)

    def integral(self, t_s):
        return self.level * np.asarray(t_s, dtype=np.float64)

    def value(self, t_s):
        return np.full(np.shape(t_s), self.level, dtype=np.float64)

    @property
    def average(self) -> float:
        return float(self.level)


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


WAVEFORMS: dict[str, type[Waveform]] = {c.kind: c for c in (Square, OOK, FSK, Sine, Constant)}


def waveform_from_dict(spec: dict) -> Waveform:
    """Build a waveform from ``{"kind": name, parameters…}`` (see each class for parameters)."""
    spec = dict(spec)
    kind = check_choice("waveform", spec.pop("kind", None), sorted(WAVEFORMS))
    try:
        return WAVEFORMS[kind](**spec)
    except TypeError as err:
        raise ParameterError("waveform", spec, f"parameters of a '{kind}' waveform ({err})") from None


def tag_frequencies(waveforms: dict) -> dict[str, float]:
    """``{led_id: frequency_hz}`` of the LEDs whose waveform is a tag tone (square or sine).

    The one definition of a scene's candidate frequencies, used by the chain, sweeps and datasets.
    """
    return {k: float(w.frequency_hz) for k, w in waveforms.items()
            if isinstance(w, Square | Sine)}
