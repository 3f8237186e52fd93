"""τ_row calibration (Fig. 3.2) on exact window-mean profiles."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect.calibration import calibrate_row_time, fit_row_time
from vlcsim.detect.synthetic import row_means
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Square


def test_row_time_recovered_from_a_200_to_2000_hz_sweep():
    cam = get_preset("iphone6").scaled(816)  # 612 rows, τ_row = 4·12.65 µs
    rng = np.random.default_rng(2)
    freqs = np.linspace(200, 2000, 10) + 37.0  # keep off the 1/τ_exp nulls
    profiles = [row_means(Square(f, phase_rad=rng.uniform(0, 2 * np.pi)), cam, exposure_s=2e-4)
                + rng.normal(0, 0.02, cam.height) for f in freqs]
    fit = calibrate_row_time(profiles, freqs)
    assert fit.row_time_s == pytest.approx(cam.row_time_s, rel=2e-3)
    assert 0 < fit.stderr_s < 2e-3 * cam.row_time_s
    assert abs(fit.row_time_s - cam.row_time_s) < 5 * fit.stderr_s + 1e-3 * cam.row_time_s
    assert fit.r_value > 0.9999


def test_fit_is_exact_on_a_line_and_needs_three_points():
    f = np.array([200.0, 700.0, 1500.0, 2000.0])
    fit = fit_row_time(f, 12.65e-6 * f + 1e-4)
    assert fit.row_time_s == pytest.approx(12.65e-6, rel=1e-10)
    assert fit.intercept_cycles == pytest.approx(1e-4, abs=1e-12)
    with pytest.raises(ParameterError):
        fit_row_time([200.0, 400.0], [0.1, 0.2])
