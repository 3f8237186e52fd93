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


# --- The integration window recovered from band edges (issue 21) ---

def _window_from_band_edges(profile: np.ndarray, row_time_s: float) -> float:
    """The box window (s) behind a square wave's row profile: its edges are linear ramps that
    climb the whole swing in τ_exp, so the steepest step between two rows is τ_row/τ_exp of it
    (at least two rows lie on every ramp of a window ≥ 2 rows)."""
    swing = (profile - profile.min()) / np.ptp(profile)
    return row_time_s / np.max(np.abs(np.diff(swing)))


@pytest.mark.parametrize("rule, rows", [("floor", 2.0), ("none", 60e-6 * 47.54e3)])
def test_band_edges_give_the_integration_window(rule, rows):
    """A 1 kHz square tag seen by the lumia1020 (native rows) asked for 60 µs: its band edges
    ramp over 2 rows (42.07 µs) with the preset's whole-row rule, 2.85 rows (60 µs) without."""
    import dataclasses

    from vlcsim.detect.synthetic import band_frame
    from vlcsim.waveforms import Square

    cam = dataclasses.replace(get_preset("lumia1020").cropped(24, 120), exposure_rounding=rule)
    frame = band_frame(cam, exposure_s=60e-6, t0_s=3.3e-6, wall_waveform=Square(1000.0),
                       wall_level=1.0, ambient=0.1)
    window = _window_from_band_edges(frame.mean(axis=1), cam.row_time_s)
    assert window / cam.row_time_s == pytest.approx(rows, rel=1e-3)
    assert window == pytest.approx(42.07e-6 if rule == "floor" else 60e-6, rel=1e-3)


def test_integration_window_rule():
    from vlcsim.timing import integration_window_s

    assert integration_window_s(2.5e-5, line_time_s=1e-5) == 2.5e-5
    assert integration_window_s(2.5e-5, line_time_s=1e-5, rounding="floor") == pytest.approx(2e-5)
    assert integration_window_s(2.5e-5, line_time_s=1e-5, rounding="nearest") == pytest.approx(3e-5)
    assert integration_window_s(1e-6, line_time_s=1e-5, rounding="floor") == pytest.approx(1e-5)
    for kwargs, name in [({"rounding": "up"}, "exposure_rounding"),
                         ({"line_time_s": 0.0, "rounding": "floor"}, "row_time_s")]:
        with pytest.raises(ParameterError) as err:
            integration_window_s(2.5e-5, **{"line_time_s": 1e-5, **kwargs})
        assert err.value.name == name
    with pytest.raises(ParameterError, match="exposure_s"):
        integration_window_s(-1.0, line_time_s=1e-5)


def test_render_timing_reports_requested_and_effective_exposure():
    from vlcsim.render import timing_for

    t = timing_for(get_preset("lumia1020").scaled(640), exposure_s=60e-6).to_dict()
    assert t["requested_exposure_s"] == 60e-6
    assert t["exposure_s"] == pytest.approx(2 / 47.54e3, rel=1e-12)
    assert RollingShutter(rows=4, columns=3, row_time_s=1e-5, exposure_s=2e-5).to_dict()[
        "requested_exposure_s"] == 2e-5
