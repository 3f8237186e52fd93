"""Foreign-light waveforms (mains, fluorescent, triac, PWM, display) against hand-derived closed
forms, and the tag / non-tag split."""

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.waveforms import (
    INTERFERENCE_KINDS,
    PWM,
    Display,
    Fluorescent,
    Mains,
    Square,
    Triac,
    is_tag,
    tag_frequencies,
    waveform_from_dict,
)


def test_rectified_mains_window_means():
    w = Mains(mains_hz=50.0)
    omega = 2 * np.pi * 50.0
    # Inside the first half cycle: ∫_a^b |sin ωt| dt = (cos ωa − cos ωb)/ω.
    a, b = 1.3e-3, 7.9e-3
    assert w.mean(a, b) == pytest.approx((np.cos(omega * a) - np.cos(omega * b)) / omega / (b - a),
                                         rel=1e-12)
    # Whole half cycles, far from t = 0: mean 2/π; across a zero crossing, both halves add.
    assert w.mean(1e4, 1e4 + 0.03) == pytest.approx(2 / np.pi, rel=1e-9)
    a, b = 8e-3, 13e-3  # the half cycle ends at 10 ms
    expected = ((np.cos(omega * a) + 1) + (1 - np.cos(omega * (b - 0.01)))) / omega
    assert w.mean(a, b) == pytest.approx(expected / (b - a), rel=1e-12)
    # depth blends in a constant: m = 1 − δ + δ|sin|.
    half = Mains(mains_hz=60.0, depth=0.3, phase_rad=0.4)
    assert half.average == pytest.approx(0.7 + 0.3 * 2 / np.pi, rel=1e-12)


def test_triac_cut_window_means():
    cut = np.radians(70.0)
    w = Triac(mains_hz=60.0, cut_deg=70.0)
    omega = 2 * np.pi * 60.0
    assert w.average == pytest.approx((1 + np.cos(cut)) / np.pi, rel=1e-12)
    a, b = 0.2 * cut / omega, 0.9 * cut / omega  # before the firing angle: dark
    assert w.mean(a, b) == 0.0
    a, b = 1.1 * cut / omega, 2.9 / omega  # after it: the line's sin
    assert w.mean(a, b) == pytest.approx((np.cos(omega * a) - np.cos(omega * b)) / omega / (b - a),
                                         rel=1e-12)
    assert w.mean(123.0, 123.0 + 5 / 120) == pytest.approx((1 + np.cos(cut)) / np.pi, rel=1e-9)


@pytest.mark.parametrize("w", [Fluorescent(), Mains(mains_hz=60.0, persistence_s=1e-2, depth=0.8),
                               Triac(cut_deg=110.0, persistence_s=2e-3, phase_rad=1.0)])
def test_persistence_is_the_first_order_low_pass_in_steady_state(w):
    # τ dy/dt = x − y integrated over [a, b]: τ (y(b) − y(a)) = ∫x − ∫y, with x the same lamp
    # without persistence; DC gain 1: the mean over whole half cycles is the driver's.
    bare = type(w)(mains_hz=w.mains_hz, depth=1.0, persistence_s=0.0, cut_deg=w.cut_deg,
                   phase_rad=w.phase_rad)
    lit = type(w)(mains_hz=w.mains_hz, depth=1.0, persistence_s=w.persistence_s,
                  cut_deg=w.cut_deg, phase_rad=w.phase_rad)
    tau = w.persistence_s
    for a, b in [(0.0, 3.3e-3), (1.7e-3, 2.2e-2), (40.0, 40.0 + 4.1e-3)]:
        lhs = tau * (lit.value(b) - lit.value(a))
        rhs = (b - a) * (bare.mean(a, b) - lit.mean(a, b))
        assert lhs == pytest.approx(rhs, rel=1e-7, abs=1e-13)
    assert lit.average == pytest.approx(bare.average, rel=1e-12)
    assert lit.mean(7.0, 7.0 + 1 / w.mains_hz) == pytest.approx(bare.average, rel=1e-9)
    # Periodic steady state: the light is continuous and repeats every half cycle.
    t = np.linspace(0.0, 0.02, 7)
    np.testing.assert_allclose(lit.value(t + 0.5 / w.mains_hz), lit.value(t), atol=1e-12)


def test_pwm_and_display_window_means():
    p = PWM(pwm_hz=20000.0, duty=0.1, phase_rad=0.0)
    assert p.mean(2e-6, 4e-6) == 1.0 and p.mean(6e-6, 49e-6) == 0.0  # on for the first 5 µs
    assert p.mean(1.0, 1.0 + 7 / 20000) == pytest.approx(0.1, rel=1e-9)
    assert p.to_dict() == {"kind": "pwm", "pwm_hz": 20000.0, "duty": 0.1, "phase_rad": 0.0}
    # Display over N whole backlight cycles: Σ over the on-intervals [nT, nT + dT] of
    # (1 − δ/2) + (δ/2) cos(ω_r t + φ), summed interval by interval.
    d = Display(refresh_hz=60.0, backlight_hz=1234.5, backlight_duty=0.3, refresh_depth=0.5,
                refresh_phase_rad=1.1)
    t_b, omega = 1 / 1234.5, 2 * np.pi * 60.0
    for n0, n in [(0, 1), (3, 17), (1000, 250)]:
        total = 0.0
        for k in range(n0, n0 + n):
            s, e = k * t_b, (k + 0.3) * t_b
            total += 0.75 * (e - s) + 0.25 * (np.sin(omega * e + 1.1) - np.sin(omega * s + 1.1)) / omega
        assert d.mean(n0 * t_b, (n0 + n) * t_b) == pytest.approx(total / (n * t_b), rel=1e-9)
    assert Display(refresh_depth=0.0).mean(0.0, 1.0) == pytest.approx(0.5, rel=1e-12)
    assert d.value(0.5 * t_b) == pytest.approx(0.0) and d.value(0.1 * t_b) == pytest.approx(
        1 - 0.5 * (1 - np.cos(omega * 0.1 * t_b + 1.1)) / 2)


def test_oscillator_offset_and_the_tag_split():
    off = Square(1000.0, frequency_error=-0.02, phase_rad=0.3)
    ref = Square(980.0, phase_rad=0.3)
    t = np.linspace(0.0, 0.01, 97)
    np.testing.assert_allclose(off.mean(t, t + 1e-4), ref.mean(t, t + 1e-4), rtol=1e-12)
    assert Square(1000.0).to_dict() == {"kind": "square", "frequency_hz": 1000.0, "duty": 0.5,
                                        "phase_rad": 0.0, "rise_s": 0.0, "fall_s": 0.0}
    with pytest.raises(ParameterError, match="frequency_error"):
        Square(1000.0, frequency_error=0.5)
    waves = {"tag": off, "lamp": Fluorescent(), "screen": Display(), "pwm": PWM(700.0),
             "dimmer": Triac(), "mains": Mains()}
    assert tag_frequencies(waves) == {"tag": 1000.0}  # the channel, not the offset
    for w in waves.values():
        assert is_tag(w) == (w is off)
        again = waveform_from_dict(w.to_dict())
        assert again.to_dict() == w.to_dict()
        np.testing.assert_allclose(again.mean(t, t + 3e-4), w.mean(t, t + 3e-4), rtol=1e-12)
    assert set(INTERFERENCE_KINDS) == {w.kind for k, w in waves.items() if k != "tag"}
