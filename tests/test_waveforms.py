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


def riemann_mean(w, a, b, n=400_000):
    t = a + (np.arange(n) + 0.5) * (b - a) / n
    return w.value(t).mean()


@pytest.mark.parametrize("w", WAVES, ids=lambda w: w.kind)
def test_window_mean_matches_numerical_integral(w):
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 0.05, 8)
    b = a + rng.uniform(1e-5, 3e-3, 8)
    ref = [riemann_mean(w, x, y) for x, y in zip(a, b, strict=True)]
    np.testing.assert_allclose(w.mean(a, b), ref, atol=2e-5)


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
