import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.timing import RollingShutter


def test_row_windows_follow_the_readout():
    rs = RollingShutter(rows=4, columns=3, row_time_s=1e-5, exposure_s=2e-5, blanking_s=1e-5,
                        t0_s=0.5)
    np.testing.assert_allclose(rs.row_windows(), [[0.5, 0.50002], [0.50001, 0.50003],
                                                  [0.50002, 0.50004], [0.50003, 0.50005]])
    assert rs.frame_period_s == pytest.approx(5e-5)
    assert rs.row_windows(frame=2)[0, 0] == pytest.approx(0.5 + 1e-4)
    assert rs.digital_frequency(1000.0) == pytest.approx(0.01)


@pytest.mark.parametrize("kwargs, name", [
    ({"rows": 0}, "rows"), ({"row_time_s": 0.0}, "row_time_s"), ({"exposure_s": -1.0}, "exposure_s"),
    ({"exposure_s": 1.0}, "exposure_s"), ({"blanking_s": -1e-3}, "blanking_s"),
    ({"t0_s": float("nan")}, "t0_s"),
])
def test_bad_timing(kwargs, name):
    base = {"rows": 100, "columns": 10, "row_time_s": 1e-5, "exposure_s": 1e-4}
    with pytest.raises(ParameterError) as err:
        RollingShutter(**{**base, **kwargs})
    assert err.value.name == name


def test_frequency_at_nyquist_is_refused():
    rs = RollingShutter(rows=100, columns=10, row_time_s=1e-5, exposure_s=1e-4)
    assert rs.check_frequency(49_999.0) == 49_999.0
    with pytest.raises(ParameterError, match="Nyquist"):
        rs.check_frequency(50_000.0)


def test_scaled_preset_keeps_frame_period_and_fov():
    cam = get_preset("iphone6")
    small = cam.scaled(160)
    assert small.height == 120
    assert small.frame_period_s == pytest.approx(cam.frame_period_s)
    assert small.fov_x_deg == pytest.approx(cam.fov_x_deg, rel=1e-3)
    with pytest.raises(ParameterError):
        cam.scaled(160, 160)
