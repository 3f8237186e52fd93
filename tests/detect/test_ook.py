"""Manchester OOK decoding (vlcsim.detect.ook) on exact window-mean profiles."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect.ook import bit_errors, decode_manchester
from vlcsim.detect.synthetic import row_means
from vlcsim.waveforms import OOK


@pytest.mark.parametrize("phase", [0.0, 1.0, 4.0])
def test_manchester_bits_decoded_through_a_trend_and_noise(phase):
    cam = get_preset("generic640")  # 480 rows, 69.4 µs per row
    bits = (1, 0, 1, 1, 0, 0, 1, 0)
    rate = 1000.0  # 7.2 rows per chip
    m = row_means(OOK(bits, rate, phase_rad=phase), cam, exposure_s=1e-5)
    ramp = np.linspace(1.0, 2.5, cam.height)  # non-uniform illumination
    rng = np.random.default_rng(0)
    prof = (0.2 + m) * ramp + rng.normal(0, 0.05, cam.height)
    res = decode_manchester(prof, symbol_rate_hz=rate, row_time_s=cam.row_time_s)
    assert res.violations == 0
    assert len(res.bits) >= 30
    assert bit_errors(res.bits, bits) == 0
    assert res.chip_rows == pytest.approx(1 / (2 * rate * cam.row_time_s))


def test_bit_errors_counts_mismatches_after_the_best_cyclic_shift():
    assert bit_errors([0, 1, 1, 0, 1, 1], [1, 1, 0]) == 0
    assert bit_errors([0, 1, 1, 1, 1, 1], [1, 1, 0]) == 1
