"""Waveforms: window means against hand-derived closed forms (trapezoid areas of the ramps, chip
sums of OOK, each FSK symbol's square wave), additivity, far-from-zero exactness, parameters."""

import math

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.waveforms import FSK, OOK, Constant, Sine, Square, waveform_from_dict

WAVES = [
    Square(1000.0, 0.3, 1.0),
    Square(777.0, 0.5, 0.3, rise_s=1e-4, fall_s=2e-4),
    OOK((1, 0, 1, 1), 2000.0, manchester=True, phase_rad=0.4, rise_s=5e-5, fall_s=5e-5),
    OOK((1, 0, 0, 0, 1), 1000.0, manchester=False),
    Sine(500.0, 0.7, 0.8),
    Constant(0.6),
    FSK((0, 1, 2, 1), 500.0, (1000.0, 2000.0, 3000.0)),
]


# ---- references written from the definitions, not from the implementation -------------------

def _ramp_integral(x, length, start_level, end_level):
    """∫_0^x of a level going linearly from ``start_level`` to ``end_level`` over ``length``,
    then staying at ``end_level`` (x ≥ 0): a trapezoid, then a rectangle."""
    if length == 0 or x >= length:
        return (start_level + end_level) / 2 * length + end_level * (x - length)
    return start_level * x + (end_level - start_level) * x * x / (2 * length)


def square_integral(w: Square, t):
    """∫ of a trapezoidal pulse train from its on-edge t0 = −φ/(2πf): rise 0→1 over ``rise_s``,
    on until duty·T, fall 1→0 over ``fall_s``, off until T."""
    period, on = 1 / w.frequency_hz, w.duty / w.frequency_hz
    t0 = -w.phase_rad / (2 * math.pi * w.frequency_hz)

    def within(x):  # 0 ≤ x ≤ T
        if x <= on:
            return _ramp_integral(x, w.rise_s, 0.0, 1.0)
        return _ramp_integral(on, w.rise_s, 0.0, 1.0) + _ramp_integral(x - on, w.fall_s, 1.0, 0.0)

    k = math.floor((t - t0) / period)
    return k * within(period) + within(t - t0 - k * period)


def ook_integral(w: OOK, t):
    """∫ of the chip sequence (Manchester: bit b → chips 1−b, b), each chip starting with a ramp
    from the previous chip's level when the level changes (rise_s up, fall_s down)."""
    chips = [c for b in w.bits for c in ((1 - b, b) if w.manchester else (b,))]
    chip_s = 1 / (w.symbol_rate_hz * (2 if w.manchester else 1))
    packet_s = chip_s * len(chips)
    t0 = -w.phase_rad / (2 * math.pi) * packet_s

    def chip(i, x):
        prev, cur = chips[i - 1], chips[i]
        ramp = 0.0 if prev == cur else (w.rise_s if cur > prev else w.fall_s)
        return _ramp_integral(x, ramp, float(prev), float(cur))

    def within(x):  # 0 ≤ x ≤ packet
        i = min(int(x // chip_s), len(chips) - 1)
        return sum(chip(j, chip_s) for j in range(i)) + chip(i, x - i * chip_s)

    k = math.floor((t - t0) / packet_s)
    return k * within(packet_s) + within(t - t0 - k * packet_s)


def fsk_integral(w: FSK, t):
    """∫ of FSK: symbol s is a duty-``duty`` square wave at ``frequencies_hz[s]`` restarted at
    phase 0 every symbol period: ∫_0^x = ⌊xf⌋·duty/f + min(frac(xf), duty)/f."""
    ts = 1 / w.symbol_rate_hz

    def sym(s, x):
        f = w.frequencies_hz[s]
        whole = math.floor(x * f)
        return (whole * w.duty + min(x * f - whole, w.duty)) / f

    packet = sum(sym(s, ts) for s in w.symbols)
    k = math.floor(t / ts)
    n, i = divmod(k, len(w.symbols))
    return n * packet + sum(sym(s, ts) for s in w.symbols[:i]) + sym(w.symbols[i], t - k * ts)


def sine_integral(w: Sine, t):
    om = 2 * math.pi * w.frequency_hz
    return t / 2 - w.depth / (2 * om) * math.cos(om * t + w.phase_rad)


def constant_integral(w: Constant, t):
    return w.level * t


REFERENCE = {"square": square_integral, "ook": ook_integral, "fsk": fsk_integral,
             "sine": sine_integral, "constant": constant_integral}


def reference_mean(w, a, b):
    ref = REFERENCE[w.kind]
    return (ref(w, b) - ref(w, a)) / (b - a)


@pytest.mark.parametrize("w", WAVES, ids=lambda w: w.kind)
def test_window_mean_matches_the_closed_form(w):
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 0.05, 64)
    b = a + rng.uniform(1e-5, 3e-3, 64)
    ref = [reference_mean(w, x, y) for x, y in zip(a, b, strict=True)]
    np.testing.assert_allclose(w.mean(a, b), ref, rtol=0, atol=1e-12)


def test_square_ramps_are_trapezoids():
    f, rise, fall = 777.0, 1e-4, 2e-4
    w, period = Square(f, 0.5, 0.0, rise_s=rise, fall_s=fall), 1 / f
    on = 0.5 * period
    # On the rise the level is t/rise: a window's mean is the level at its midpoint.
    assert w.mean(0.2e-4, 0.7e-4) == pytest.approx(0.45e-4 / rise, abs=1e-12)
    assert w.mean(0.0, rise) == pytest.approx(0.5, abs=1e-12)               # whole rise
    assert w.mean(on, on + fall) == pytest.approx(0.5, abs=1e-12)           # whole fall
    # Mid-rise to mid-fall: trapezoids 3/8·rise and 3/8·fall around the flat top.
    area = 3 / 8 * rise + (on - rise) + 3 / 8 * fall
    assert w.mean(rise / 2, on + fall / 2) == pytest.approx(area / (on + fall / 2 - rise / 2),
                                                            abs=1e-12)
    # A whole period: duty − rise·f/2 + fall·f/2, wherever it starts.
    starts = np.linspace(-1e-3, 1e-3, 11)
    np.testing.assert_allclose(w.mean(starts, starts + period), 0.5 - rise * f / 2 + fall * f / 2,
                               rtol=0, atol=1e-12)
    assert w.average == pytest.approx(0.5 - rise * f / 2 + fall * f / 2, abs=1e-15)


def test_ook_window_means_are_chip_sums():
    # Manchester 1,0,1,1 → chips 0 1 | 1 0 | 0 1 | 0 1, a chip is 1/(2·2000 Hz) = 0.25 ms.
    w, c = OOK((1, 0, 1, 1), 2000.0, manchester=True), 0.25e-3
    chips = [0, 1, 1, 0, 0, 1, 0, 1]
    for k, m in [(0, 1), (1, 3), (0, 8), (2, 7), (3, 5)]:
        assert w.mean(k * c, m * c) == pytest.approx(sum(chips[k:m]) / (m - k), abs=1e-12)
    # Partial chips: ½ chip of 0, a chip of 1, ¼ chip of 1 → 1.25/1.75.
    assert w.mean(0.5 * c, 2.25 * c) == pytest.approx(1.25 / 1.75, abs=1e-12)
    # With ramps each rise loses rise/2 and each fall adds fall/2: 3 rises (chips 1, 5, 7) and
    # 3 falls (chips 3, 6, and chip 0 after the packet's last chip 1).
    r, fl = 5e-5, 3e-5
    ramped = OOK((1, 0, 1, 1), 2000.0, manchester=True, rise_s=r, fall_s=fl)
    assert ramped.mean(0.0, 8 * c) == pytest.approx((4 * c - 3 * r / 2 + 3 * fl / 2) / (8 * c),
                                                    abs=1e-12)
    # Inside the second chip's rise the level is (t − c)/r.
    assert ramped.mean(c, c + r) == pytest.approx(0.5, abs=1e-12)
    assert ramped.mean(c + r / 4, c + r / 2) == pytest.approx(3 / 8, abs=1e-12)
    # No Manchester: the bits are the chips (1 ms each); the phase moves the packet start.
    plain = OOK((1, 0, 0, 0, 1), 1000.0, manchester=False, phase_rad=2 * math.pi / 5)
    assert plain.mean(-1e-3, 0.0) == pytest.approx(1.0, abs=1e-12)           # bit 0 is at −1 ms
    assert plain.mean(0.0, 3e-3) == pytest.approx(0.0, abs=1e-12)
    assert plain.mean(2.5e-3, 4e-3) == pytest.approx(2 / 3, abs=1e-12)          # ½ ms off, 1 on


def test_fsk_symbols_are_square_waves_at_their_frequencies():
    # 2 ms symbols at 1, 2 and 3 kHz (2, 4, 6 whole periods, duty ½).
    w = FSK((0, 1, 2, 1), 500.0, (1000.0, 2000.0, 3000.0))
    assert w.mean(0.0, 0.5e-3) == pytest.approx(1.0, abs=1e-12)              # 1 kHz on-time
    assert w.mean(0.5e-3, 1e-3) == pytest.approx(0.0, abs=1e-12)
    assert w.mean(2e-3, 2.25e-3) == pytest.approx(1.0, abs=1e-12)            # 2 kHz on-time
    assert w.mean(4e-3, 4e-3 + 1 / 6000) == pytest.approx(1.0, abs=1e-12)    # 3 kHz on-time
    np.testing.assert_allclose(w.mean(np.arange(4) * 2e-3, np.arange(1, 5) * 2e-3), 0.5,
                               rtol=0, atol=1e-12)
    # A symbol period that is not a whole number of periods: 1.7 kHz over 1/300 s = 5.667
    # periods; the symbol restarts at phase 0, so its on-time is 6 × (½/1700) s.
    odd = FSK((0, 1), 300.0, (1000.0, 1700.0))
    ts = 1 / 300
    assert odd.mean(ts, 2 * ts) == pytest.approx(6 * 0.5 / 1700 / ts, abs=1e-12)
    assert odd.mean(0.0, ts) == pytest.approx((3 * 0.5 / 1000 + 1 / 3 / 1000) / ts, abs=1e-12)


@pytest.mark.parametrize("w", WAVES, ids=lambda w: w.kind)
def test_window_mean_is_additive_and_exact_far_from_zero(w):
    a, b, c = 1e4 + 1.1e-4, 1e4 + 7.3e-4, 1e4 + 2.9e-3
    whole = w.mean(a, c) * (c - a)
    parts = w.mean(a, b) * (b - a) + w.mean(b, c) * (c - b)
    assert whole == pytest.approx(parts, abs=1e-12)
    # 1e4 s is a whole number of periods of every waveform here: far from t = 0 the mean is the
    # same to ~1e-9, i.e. whole cycles are counted exactly rather than cancelled in float64.
    assert w.mean(a, c) == pytest.approx(w.mean(a - 1e4, c - 1e4), abs=1e-9)


def test_square_closed_forms():
    sq = Square(1000.0, duty=0.25)
    assert sq.mean(0.0, 2.5e-4) == pytest.approx(1.0)  # inside the on-time
    assert sq.mean(3e-4, 9e-4) == pytest.approx(0.0)  # inside the off-time
    # A whole number of periods gives the duty whatever the start: the contrast vanishes.
    starts = np.linspace(0, 1e-3, 37)
    np.testing.assert_allclose(sq.mean(starts, starts + 3e-3), 0.25, atol=1e-12)
    # Phase shifts the on-edge to t = −phase/(2πf).
    shifted = Square(1000.0, duty=0.25, phase_rad=np.pi / 2)
    assert shifted.mean(-2.5e-4, 0.0) == pytest.approx(1.0)


def test_manchester_mean_is_half_and_bits_are_ieee():
    w = OOK((0, 1), 1000.0)  # 0 → on-off, 1 → off-on: chips 1,0,0,1
    np.testing.assert_allclose(w.value(np.array([0.25e-3, 0.75e-3, 1.25e-3, 1.75e-3])),
                               [1, 0, 0, 1])
    assert w.average == pytest.approx(0.5)


def test_round_trip_dict():
    for w in WAVES:
        again = waveform_from_dict(w.to_dict())
        t = np.linspace(0, 0.01, 101)
        np.testing.assert_array_equal(again.mean(t, t + 1e-3), w.mean(t, t + 1e-3))


@pytest.mark.parametrize("make, name", [
    (lambda: Square(-5.0), "frequency_hz"),
    (lambda: Square(100.0, duty=1.0), "duty"),
    (lambda: Square(100.0, duty=0.5, rise_s=6e-3), "rise_s"),
    (lambda: OOK((0, 2), 100.0), "bits"),
    (lambda: Sine(100.0, depth=2.0), "depth"),
    (lambda: FSK((0, 3), 100.0, (1000.0, 2000.0)), "symbols"),
    (lambda: waveform_from_dict({"kind": "triangle"}), "waveform"),
])
def test_bad_parameters_name_the_parameter(make, name):
    with pytest.raises(ParameterError) as err:
        make()
    assert err.value.name == name and "\n" not in str(err.value)


def test_jittered_square_window_means_are_sums_over_its_edges():
    """Edge jitter: the exact window mean equals the overlap of the window with the explicit on-
    intervals [nominal on-edge + δ_on, nominal off-edge + δ_off] rebuilt from the same draws; the
    edge displacements have the declared rms; jitter 0 is the plain square wave."""
    from vlcsim.waveforms import JITTER_CYCLES

    f, duty, sigma = 4000.0, 0.4, 8e-6
    w = Square(f, duty, phase_rad=0.7, jitter_s=sigma, jitter_seed=5)
    period = 1 / f
    lim = 0.45 * min(duty, 1 - duty) * period
    on, off = np.clip(np.random.default_rng(5).normal(0, sigma, (2, JITTER_CYCLES)), -lim, lim)
    t_on0 = -0.7 / (2 * np.pi * f)  # nominal on-edge of cycle 0
    k = np.arange(-2, 60)
    starts = t_on0 + k * period + on[k % JITTER_CYCLES]
    ends = t_on0 + k * period + duty * period + off[k % JITTER_CYCLES]
    rng = np.random.default_rng(2)
    a = rng.uniform(0, 0.012, 200)
    b = a + rng.uniform(1e-6, 8e-4, 200)
    overlap = np.clip(np.minimum(b[:, None], ends) - np.maximum(a[:, None], starts), 0, None).sum(1)
    np.testing.assert_allclose(w.mean(a, b), overlap / (b - a), rtol=0, atol=1e-9)
    assert np.std(np.concatenate([on, off])) == pytest.approx(sigma, rel=0.05)
    # Far from zero (table repetitions counted as integers) and additivity hold as before.
    t = 1e4 + 1.1e-4
    assert w.mean(t, t + 7e-4) * 7e-4 == pytest.approx(
        w.mean(t, t + 3e-4) * 3e-4 + w.mean(t + 3e-4, t + 7e-4) * 4e-4, abs=1e-12)
    assert w.average == pytest.approx(duty + (off - on).mean() / period, abs=1e-12)
    plain = Square(f, duty, phase_rad=0.7)
    np.testing.assert_array_equal(Square(f, duty, phase_rad=0.7, jitter_s=0.0).mean(a, b),
                                  plain.mean(a, b))
    assert waveform_from_dict(w.to_dict()).mean(a, b).tolist() == w.mean(a, b).tolist()
    with pytest.raises(ParameterError, match="jitter_s"):
        Square(f, duty, rise_s=1e-5, jitter_s=1e-6)


def test_first_order_edges_follow_the_rc_equation_and_their_means_are_exact():
    """rise_tau_s/fall_tau_s (with jitter): the level solves dm/dt = (drive − m)/τ (checked by
    an independent Euler integration of the drive), and window means equal the trapezoid
    integral of that level; without jitter the steady-state level at the off-edge has the
    closed form b = (1 − e^{−T_on/τr})/(1 − e^{−T_on/τr}·e^{−T_off/τf})."""
    f, duty, tau_r, tau_f = 3000.0, 0.5, 12e-6, 30e-6
    w = Square(f, duty, jitter_s=6e-6, jitter_seed=2, rise_tau_s=tau_r, fall_tau_s=tau_f)
    t = np.linspace(0.0, 0.01, 400_001)
    dt = t[1] - t[0]
    drive = Square(f, duty, jitter_s=6e-6, jitter_seed=2).value(t)  # the same edges, instantaneous
    m = np.empty_like(t)
    m[0] = w.value(t[:1])[0]
    for i in range(1, t.size):  # implicit Euler: stable, first order in dt
        tau = tau_r if drive[i] > 0.5 else tau_f
        m[i] = (m[i - 1] + dt / tau * drive[i]) / (1 + dt / tau)
    np.testing.assert_allclose(w.value(t), m, atol=3e-3)
    a, b = 1.234e-3, 1.234e-3 + 60e-6
    inside = (t >= a) & (t <= b)
    fine = np.linspace(a, b, 20_001)
    assert w.mean(a, b) == pytest.approx(np.trapezoid(w.value(fine), fine) / (b - a), abs=1e-8)
    plain = Square(f, duty, rise_tau_s=tau_r, fall_tau_s=tau_f)
    k_on, k_off = np.exp(-duty / f / tau_r), np.exp(-(1 - duty) / f / tau_f)
    off_edge = 0.5 / f  # nominal off-edge of cycle 0 (phase 0: on-edge at t = 0)
    assert plain.value(np.array([off_edge - 1e-12]))[0] == pytest.approx(
        (1 - k_on) / (1 - k_on * k_off), abs=1e-9)
    assert inside.any() and plain.to_dict()["fall_tau_s"] == tau_f
    assert waveform_from_dict(plain.to_dict()).mean(a, b) == plain.mean(a, b)


def test_slow_fraction_mixes_a_fast_edge_with_its_rc_tail():
    """slow_fraction η: the level is (1 − η)·drive + η·(the first-order level), means likewise."""
    f, eta = 4000.0, 0.2
    kw = dict(duty=0.5, phase_rad=0.3, jitter_s=5e-6, jitter_seed=7)
    mixed = Square(f, rise_tau_s=2e-5, fall_tau_s=4e-5, slow_fraction=eta, **kw)
    rc = Square(f, rise_tau_s=2e-5, fall_tau_s=4e-5, **kw)
    fast = Square(f, **kw)
    t = np.random.default_rng(3).uniform(0, 0.02, 300)
    np.testing.assert_allclose(mixed.value(t), (1 - eta) * fast.value(t) + eta * rc.value(t), atol=1e-12)
    np.testing.assert_allclose(mixed.mean(t, t + 6e-5),
                               (1 - eta) * fast.mean(t, t + 6e-5) + eta * rc.mean(t, t + 6e-5), atol=1e-12)
    assert waveform_from_dict(mixed.to_dict()).mean(t, t + 6e-5).tolist() == mixed.mean(t, t + 6e-5).tolist()
